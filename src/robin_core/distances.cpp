// Signed distances between capsules and the plant (see distances.hpp and the Python module
// robin_pin/distances.py: the same loops and arithmetic as its numba kernels).
#include "distances.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace robin {
namespace {
const double GOLDEN = 0.5 * (std::sqrt(5.0) - 1.0);
const double INF = std::numeric_limits<double>::infinity();
}  // namespace

int64_t row_width(int64_t kind) {
  if (kind == PIPE) return 2;
  if (kind == CYLINDER) return 9;
  if (kind == TORUS) return 4;
  return 16;  // BOX; any other kind reads a torus' value and a box's normal
}

double solid_value(const double* row, double x, double y, double z) {
  const int64_t kind = static_cast<int64_t>(row[0]);
  if (kind == PIPE) return std::hypot(x, y) - row[1];
  if (kind == CYLINDER) {
    const double wx = x - row[1], wy = y - row[2], wz = z - row[3];
    const double t = wx * row[4] + wy * row[5] + wz * row[6];
    const double rx = wx - t * row[4], ry = wy - t * row[5], rz = wz - t * row[6];
    const double dr = std::sqrt(rx * rx + ry * ry + rz * rz) - row[8];
    const double half = 0.5 * row[7];
    const double da = std::fabs(t - half) - half;
    if (dr > 0.0 && da > 0.0) return std::hypot(dr, da);
    return py_max(dr, da);
  }
  if (kind == BOX) {
    const double wx = x - row[1], wy = y - row[2], wz = z - row[3];
    double outside = 0.0, inside = -INF;
    for (int i = 0; i < 3; ++i) {
      const double local = row[4 + i] * wx + row[7 + i] * wy + row[10 + i] * wz;
      const double d = std::fabs(local) - row[13 + i];
      const double positive = py_max(d, 0.0);
      outside += positive * positive;
      inside = py_max(inside, d);
    }
    return outside > 0.0 ? std::sqrt(outside) : inside;
  }
  return std::hypot(std::hypot(x, y) - row[1], z - row[2]) - row[3];  // TORUS
}

void solid_normal(const double* row, double x, double y, double z, double* out) {
  const int64_t kind = static_cast<int64_t>(row[0]);
  out[0] = out[1] = out[2] = 0.0;
  if (kind == PIPE || kind == TORUS) {
    const double rho = std::hypot(x, y);
    double ex = 1.0, ey = 0.0;
    if (rho > 0.0) ex = x / rho, ey = y / rho;
    if (kind == PIPE) {
      out[0] = ex, out[1] = ey;
      return;
    }
    const double dr = rho - row[1], dz = z - row[2];
    const double r = std::hypot(dr, dz);
    if (r > 0.0) {
      out[0] = dr * ex / r, out[1] = dr * ey / r, out[2] = dz / r;
    } else {
      out[2] = 1.0;
    }
    return;
  }
  if (kind == CYLINDER) {
    const double ux = row[4], uy = row[5], uz = row[6];
    const double wx = x - row[1], wy = y - row[2], wz = z - row[3];
    const double t = wx * ux + wy * uy + wz * uz;
    double rx = wx - t * ux, ry = wy - t * uy, rz = wz - t * uz;
    const double rn = std::sqrt(rx * rx + ry * ry + rz * rz);
    if (rn > 0.0) {
      rx = rx / rn, ry = ry / rn, rz = rz / rn;
    } else if (std::fabs(uz) < 0.9) {  // on the axis: any direction normal to it
      rx = -uy, ry = ux, rz = 0.0;
    } else {
      rx = 1.0, ry = 0.0, rz = 0.0;
    }
    const double dr = rn - row[8];
    const double half = 0.5 * row[7];
    const double da = std::fabs(t - half) - half;
    const double sign = t > half ? 1.0 : -1.0;
    if (dr > 0.0 && da > 0.0) {
      const double r = std::hypot(dr, da);
      out[0] = (dr * rx + da * sign * ux) / r;
      out[1] = (dr * ry + da * sign * uy) / r;
      out[2] = (dr * rz + da * sign * uz) / r;
    } else if (dr > da) {
      out[0] = rx, out[1] = ry, out[2] = rz;
    } else {
      out[0] = sign * ux, out[1] = sign * uy, out[2] = sign * uz;
    }
    return;
  }
  // BOX: the gradient in box axes, then turned into frame 0
  const double wx = x - row[1], wy = y - row[2], wz = z - row[3];
  double g[3] = {0.0, 0.0, 0.0};
  double outside = 0.0, best = -INF;
  int k = 0;
  for (int i = 0; i < 3; ++i) {
    const double local = row[4 + i] * wx + row[7 + i] * wy + row[10 + i] * wz;
    const double d = std::fabs(local) - row[13 + i];
    const double positive = py_max(d, 0.0);
    g[i] = std::copysign(positive, local);
    outside += positive * positive;
    if (d > best) best = d, k = i;
  }
  if (outside > 0.0) {
    outside = std::sqrt(outside);
    for (double& gi : g) gi = gi / outside;
  } else {
    const double local = row[4 + k] * wx + row[7 + k] * wy + row[10 + k] * wz;
    g[0] = g[1] = g[2] = 0.0;
    g[k] = local >= 0.0 ? 1.0 : -1.0;
  }
  for (int i = 0; i < 3; ++i)
    out[i] = row[4 + 3 * i] * g[0] + row[5 + 3 * i] * g[1] + row[6 + 3 * i] * g[2];
}

double along(const double* row, const double* a, const double* b, double t) {
  return solid_value(row, a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]),
                     a[2] + t * (b[2] - a[2]));
}

double golden(const double* row, const double* a, const double* b, double lo, double hi) {
  double x1 = hi - GOLDEN * (hi - lo);
  double x2 = lo + GOLDEN * (hi - lo);
  double f1 = along(row, a, b, x1), f2 = along(row, a, b, x2);
  for (int iteration = 0; iteration < SEARCH_ITERATIONS; ++iteration) {
    if (f1 <= f2) {
      hi = x2, x2 = x1, f2 = f1;
      x1 = hi - GOLDEN * (hi - lo);
      f1 = along(row, a, b, x1);
    } else {
      lo = x1, x1 = x2, f1 = f2;
      x2 = lo + GOLDEN * (hi - lo);
      f2 = along(row, a, b, x2);
    }
  }
  return 0.5 * (lo + hi);
}

std::tuple<double, double> segment_parameters(double ax, double ay, double az, double bx,
                                              double by, double bz, double cx, double cy,
                                              double cz, double dx, double dy, double dz) {
  const double ux = bx - ax, uy = by - ay, uz = bz - az;
  const double vx = dx - cx, vy = dy - cy, vz = dz - cz;
  const double wx = ax - cx, wy = ay - cy, wz = az - cz;
  const double uu = ux * ux + uy * uy + uz * uz, vv = vx * vx + vy * vy + vz * vz;
  const double vw = vx * wx + vy * wy + vz * wz;
  const double uw = ux * wx + uy * wy + uz * wz;
  const double uv = ux * vx + uy * vy + uz * vz;
  const double tiny = 1e-18;
  auto unit = [](double value) { return py_min(py_max(value, 0.0), 1.0); };
  if (uu <= tiny && vv <= tiny) return {0.0, 0.0};
  if (uu <= tiny) return {0.0, unit(vw / vv)};
  if (vv <= tiny) return {unit(-uw / uu), 0.0};
  const double denom = uu * vv - uv * uv;
  const double s = denom > tiny * uu * vv ? unit((uv * vw - uw * vv) / denom) : 0.0;
  const double t = (uv * s + vw) / vv;
  if (t < 0.0) return {unit(-uw / uu), 0.0};
  if (t > 1.0) return {unit((uv - uw) / uu), 1.0};
  return {s, t};
}

double capsule_solid(const double* row, const double* a, const double* b, double radius,
                     double* witness, double* normal) {
  const int64_t kind = static_cast<int64_t>(row[0]);
  double t = -1.0;
  if (kind == PIPE) {  // |xy| is convex along the segment: its minimum in closed form
    const double vx = b[0] - a[0], vy = b[1] - a[1];
    const double v2 = vx * vx + vy * vy;
    t = v2 > 0.0 ? py_min(py_max(-(a[0] * vx + a[1] * vy) / v2, 0.0), 1.0) : 0.0;
  } else if (kind == CYLINDER) {  // the side is nearest when the axis point is inside
    const double length = row[7];
    const double ex = row[1] + length * row[4], ey = row[2] + length * row[5],
                 ez = row[3] + length * row[6];
    const auto [s, u] =
        segment_parameters(a[0], a[1], a[2], b[0], b[1], b[2], row[1], row[2], row[3], ex, ey, ez);
    if (0.0 < u && u < 1.0) t = s;
  }
  if (t < 0.0) {
    if (kind == TORUS) {  // not convex: the best of nine samples, then golden section
      double best = INF;
      t = 0.0;
      for (int k = 0; k < 9; ++k) {
        const double value = along(row, a, b, k / 8.0);
        if (value < best) best = value, t = k / 8.0;
      }
      t = golden(row, a, b, py_max(t - 0.125, 0.0), py_min(t + 0.125, 1.0));
    } else {
      t = golden(row, a, b, 0.0, 1.0);
      double best = along(row, a, b, t);
      for (const double end : {0.0, 1.0}) {  // the search brackets the interior
        const double value = along(row, a, b, end);
        if (value < best) t = end, best = value;
      }
    }
  }
  for (int c = 0; c < 3; ++c) witness[c] = a[c] + t * (b[c] - a[c]);
  solid_normal(row, witness[0], witness[1], witness[2], normal);
  return solid_value(row, witness[0], witness[1], witness[2]) - radius;
}

double capsule_capsule(const double* a1, const double* b1, double r1, const double* a2,
                       const double* b2, double r2, double* w1, double* w2, double* normal) {
  const auto [s, t] = segment_parameters(a1[0], a1[1], a1[2], b1[0], b1[1], b1[2], a2[0],
                                         a2[1], a2[2], b2[0], b2[1], b2[2]);
  double gap2 = 0.0;
  for (int c = 0; c < 3; ++c) {
    w1[c] = a1[c] + s * (b1[c] - a1[c]);
    w2[c] = a2[c] + t * (b2[c] - a2[c]);
    normal[c] = w1[c] - w2[c];
    gap2 += normal[c] * normal[c];
  }
  const double gap = std::sqrt(gap2);
  if (gap > 0.0) {
    for (int c = 0; c < 3; ++c) normal[c] /= gap;
  } else {
    normal[0] = 0.0, normal[1] = 0.0, normal[2] = 1.0;
  }
  return gap - r1 - r2;
}

void point_rate_row(const StridedMatrixIn& joint_jacobians, const bool* support,
                    const double* point, const double* n, double* out, int64_t count,
                    double sign) {
  const double x = point[0], y = point[1], z = point[2];
  for (int64_t col = 0; col < count; ++col) {
    if (!support[col]) continue;
    const double v0 = joint_jacobians(0, col), v1 = joint_jacobians(1, col),
                 v2 = joint_jacobians(2, col);
    const double w0 = joint_jacobians(3, col), w1 = joint_jacobians(4, col),
                 w2 = joint_jacobians(5, col);
    const double vx = v0 + w1 * z - w2 * y;
    const double vy = v1 + w2 * x - w0 * z;
    const double vz = v2 + w0 * y - w1 * x;
    out[col] += sign * (n[0] * vx + n[1] * vy + n[2] * vz);
  }
}
}  // namespace robin

namespace {
using namespace robin;

// a solid row: wide enough for its kind
const double* solid_row(const VectorIn& row) {
  require(row.size() >= 1, "row: an obstacle table row (ROW,) expected");
  const int64_t width = row_width(static_cast<int64_t>(row[0]));
  require(row.size() >= width, "row: " + std::to_string(width) + " values expected for its kind");
  return row.data();
}
void three(const VectorIn& v, const char* name) {
  require(v.size() >= 3, std::string(name) + ": 3 values expected");
}
void three_out(const VectorOut& v, const char* name) {
  require(v.size() >= 3, std::string(name) + ": 3 values expected");
}
}  // namespace

void bind_distances(nb::module_& m) {
  m.def(
      "solid_value",
      [](const VectorIn& row, double x, double y, double z) {
        return solid_value(solid_row(row), x, y, z);
      },
      nb::arg("row"), nb::arg("x"), nb::arg("y"), nb::arg("z"),
      "Signed distance [m] of the point (x, y, z) to the solid ``row``.");
  m.def(
      "capsule_solid",
      [](const VectorIn& row, const VectorIn& a, const VectorIn& b, double radius,
         VectorOut witness, VectorOut normal) {
        three(a, "a"), three(b, "b"), three_out(witness, "witness"), three_out(normal, "normal");
        return capsule_solid(solid_row(row), a.data(), b.data(), radius, witness.data(),
                             normal.data());
      },
      nb::arg("row"), nb::arg("a"), nb::arg("b"), nb::arg("radius"), nb::arg("witness"),
      nb::arg("normal"),
      "Signed distance [m] of the capsule a-b, ``radius`` to the solid ``row``; writes the "
      "witness point and the unit normal.");
}
