// The developed view of the pipe surface (report eq. 18-21, and the tilt), stacked
// developed-view tasks, and LOCAL_WORLD_ALIGNED frame Jacobians from Pinocchio's data.J
// (robin_pin/developed_view.py, tasks.py, kinematics.py).
#pragma once
#include <cstdint>

#include "common.hpp"

namespace robin {

// Status codes of frame_kernel (robin_pin.developed_view.ON_AXIS, RADIAL_AXIS).
constexpr int ON_AXIS = 1, RADIAL_AXIS = 2;
// Below this distance from the pipe axis [m] (or this heading denominator) F is undefined.
constexpr double SINGULAR_TOLERANCE = 1e-9;


// A read-only view of a C-order (count, rows, cols) float64 array, e.g. frame Jacobians
// (F, 6, n); a row-major Matrix (count * rows, cols) has that layout (see lwa_jacobians).
struct Stack3 {
  const double* data;
  Eigen::Index count, rows, cols;
  double operator()(Eigen::Index i, Eigen::Index r, Eigen::Index c) const {
    return data[(i * rows + r) * cols + c];
  }
};
inline Stack3 stack_view(const Array3In& a) {
  return {a.data(), Eigen::Index(a.shape(0)), Eigen::Index(a.shape(1)), Eigen::Index(a.shape(2))};
}
// `matrix` (count * rows, cols) seen as (count, rows, cols)
inline Stack3 stack_view(const Matrix& matrix, Eigen::Index rows) {
  return {matrix.data(), rows ? matrix.rows() / rows : 0, rows, matrix.cols()};
}

// F = (l, z, h, alpha, tilt) into f (5,) and, with `rows`, M (J_bar = M J, eq. 19-21) into
// m (5, 6) of the frame with origin (x, y, oz) and z axis (zx, zy, s) in frame 0 on a pipe
// of radius R [m]: l, z, h always, alpha (row 3) only with `heading`, tilt (row 4) only
// with `tilt`; entries not asked for are not written. Returns 0, ON_AXIS or RADIAL_AXIS
// (only with `heading`; the tilt is written before that check).
int frame_kernel(double x, double y, double oz, double zx, double zy, double s, double radius,
                 bool heading, bool tilt, bool rows, VectorOut f, MatrixOut m);

// reference - state (dim,) of stacked developed-view coordinates, alpha (kind 3) wrapped to
// [-pi, pi], the others not.
Vector developed_view_error(VectorIn reference, VectorIn state, IntIn kinds);

// What developed_view_stack returns: the status of the first singular coordinate (0:
// none), the state (dim,) and d(state)/dq (dim, n) = M J (eq. 21), or (dim, 0).
struct DevelopedViewStack {
  int status;
  Vector state;
  Matrix jac;
};

// Stacked developed-view coordinates: coordinate k is kind kinds[k] (index in l, z, h,
// alpha, tilt) of frame slots[k] on a pipe of radius radii[k] [m]. origins and z axes
// (F, 3) in frame 0; l unwrapped to within pi R of previous (dim,) when `unwrap`;
// jacobians (F, 6, n) LOCAL_WORLD_ALIGNED, or count 0 for the state alone.
DevelopedViewStack developed_view_stack(const Stack3& jacobians, MatrixIn origins, MatrixIn axes,
                                        IntIn slots, IntIn kinds, VectorIn radii,
                                        VectorIn previous, bool unwrap);

// LOCAL_WORLD_ALIGNED frame Jacobians [v of the origin; omega] in frame 0 of frames with
// origins (F, 3) [m], from the world-frame joint Jacobians (6, nv) (Pinocchio's data.J):
// v + omega x O and omega in the columns `support` (F, nv) marks, zero elsewhere.
// Writes (F * 6, nv) row-major, the layout of a C-order (F, 6, nv) array, into out: zeroed
// when it has another shape, else only the support's entries are written (a buffer kept
// for the same support stays zero elsewhere).
void lwa_jacobians(StridedMatrixIn joint_jacobians, BoolMatrixIn support, MatrixIn origins,
                   Matrix& out);

}  // namespace robin
