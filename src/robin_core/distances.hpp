// Signed distances between capsules and the plant (robin_pin/distances.py): closed form or
// golden-section search along the segment. A capsule is a segment a-b (3,) [m] swept by a
// sphere of radius rho; a solid is one row (ROW,) of an obstacle table, column 0 its kind.
// Points, witnesses and normals are 3 doubles in frame 0; nothing here allocates.
#pragma once
#include <cstdint>
#include <tuple>

#include "common.hpp"

namespace robin {
// the solid kinds of column 0 and the width of a row (equal to robin_pin.distances')
constexpr int64_t PIPE = 0, CYLINDER = 1, BOX = 2, TORUS = 3;
constexpr int64_t ROW = 20;
// golden-section iterations (the bracket shrinks to 0.618^20 = 7e-5 of the segment)
constexpr int SEARCH_ITERATIONS = 20;

// Python's max(a, b) and min(a, b) (the first argument unless the second is larger/smaller)
// How many entries of a row of kind `kind` the functions here read.
int64_t row_width(int64_t kind);

// Signed distance [m] of the point (x, y, z) to the solid `row`.
double solid_value(const double* row, double x, double y, double z);
// The unit gradient of solid_value at (x, y, z) into `out` (3).
void solid_normal(const double* row, double x, double y, double z, double* out);
// solid_value at a + t (b - a).
double along(const double* row, const double* a, const double* b, double t);
// The minimiser in [lo, hi] of the solid's distance along a-b (convex: golden section).
double golden(const double* row, const double* a, const double* b, double lo, double hi);
// The parameters (s, t) in [0, 1] of the closest points a + s (b - a) and c + t (d - c) of
// two segments (closed form, degenerate segments included).
std::tuple<double, double> segment_parameters(double ax, double ay, double az, double bx,
                                              double by, double bz, double cx, double cy,
                                              double cz, double dx, double dy, double dz);
// Signed distance [m] of the capsule a-b, `radius` to the solid `row`; writes the witness
// point on the segment and the unit normal (away from the solid) into `witness`, `normal`.
double capsule_solid(const double* row, const double* a, const double* b, double radius,
                     double* witness, double* normal);
// Signed distance [m] of two capsules; writes the witness points on both segments and the
// unit normal from the second to the first into `w1`, `w2`, `normal`.
double capsule_capsule(const double* a1, const double* b1, double r1, const double* a2,
                       const double* b2, double r2, double* w1, double* w2, double* normal);

// Adds sign n . v(point) per joint to out[0..count): v = v_j + omega_j x point for the
// columns of `joint_jacobians` (6, nv >= count) (data.J, world frame) that `support` marks.
void point_rate_row(const StridedMatrixIn& joint_jacobians, const bool* support,
                    const double* point, const double* n, double* out, int64_t count,
                    double sign);
}  // namespace robin
