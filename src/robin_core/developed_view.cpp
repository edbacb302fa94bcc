// The developed view (eq. 18-21, and the tilt), the stacked developed-view tasks and the
// LOCAL_WORLD_ALIGNED frame Jacobians, loop for loop as the numba kernels they replace.
#include "developed_view.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace robin {
namespace {

using Index = Eigen::Index;

}  // namespace

int frame_kernel(double x, double y, double oz, double zx, double zy, double s, double radius,
                 bool heading, bool tilt, bool rows, VectorOut f, MatrixOut m) {
  require(f.size() >= 5, "frame_kernel: f must have 5 entries");
  require(!rows || (m.rows() >= 5 && m.cols() >= 6), "frame_kernel: m must be (5, 6)");
  const double tolerance2 = SINGULAR_TOLERANCE * SINGULAR_TOLERANCE;
  const double rho2 = x * x + y * y;
  const double rho = std::sqrt(rho2);
  if (rho < SINGULAR_TOLERANCE) return ON_AXIS;
  f[0] = radius * std::atan2(y, x);
  f[1] = oz;
  f[2] = rho - radius;
  if (rows) {
    m(0, 0) = -radius * y / rho2;
    m(0, 1) = radius * x / rho2;
    m(1, 2) = 1.0;
    m(2, 0) = x / rho;
    m(2, 1) = y / rho;
  }
  if (!(heading || tilt)) return 0;
  const double c = (-y * zx + x * zy) / rho;
  const double norm2 = s * s + c * c;  // p^2: the squared tangential part of the axis
  if (tilt) {
    const double r = (x * zx + y * zy) / rho;  // the radial part
    const double p = std::sqrt(norm2);
    f[4] = std::atan2(r, p);
    if (rows) {
      // d tilt = (p dr - r dp) / (r^2 + p^2), dp = (c dc + s ds) / p; with (u, w) =
      // (c, s) / p (0 for a radial axis, where tilt = +-pi/2 is an extremum):
      // d tilt / dO = u (-y, x, 0) / rho^2,
      // d tilt / dz = ((p x + r u y) / rho, (p y - r u x) / rho, -r w) / (r^2 + p^2)
      double u = 0.0, w = 0.0;
      if (norm2 >= tolerance2) {
        u = c / p;
        w = s / p;
      }
      const double n2 = r * r + norm2;
      m(4, 0) = -u * y / rho2;
      m(4, 1) = u * x / rho2;
      const double v0 = (p * x + r * u * y) / (rho * n2);
      const double v1 = (p * y - r * u * x) / (rho * n2);
      const double v2 = -r * w / n2;
      m(4, 3) = zy * v2 - s * v1;  // (z x v): the row acting on omega
      m(4, 4) = s * v0 - zx * v2;
      m(4, 5) = zx * v1 - zy * v0;
    }
  }
  if (!heading) return 0;
  if (norm2 < tolerance2) return RADIAL_AXIS;
  f[3] = std::atan2(s, c);
  if (rows) {
    const double k = -s / norm2;
    const double along = (x * zx + y * zy) / (rho2 * rho);
    const double v0 = -k * y / rho, v1 = k * x / rho, v2 = c / norm2;  // d alpha / d z
    m(3, 0) = k * y * along;
    m(3, 1) = -k * x * along;
    m(3, 3) = zy * v2 - s * v1;  // (z x v): the row acting on omega
    m(3, 4) = s * v0 - zx * v2;
    m(3, 5) = zx * v1 - zy * v0;
  }
  return 0;
}

Vector developed_view_error(VectorIn reference, VectorIn state, IntIn kinds) {
  require(reference.size() == state.size() && kinds.size() == state.size(),
          "developed_view_error: reference, state and kinds must have the same size");
  Vector e = reference - state;
  const double turn = 2.0 * M_PI;
  for (Index k = 0; k < e.size(); ++k)
    if (kinds[k] == 3) e[k] -= turn * py_round(e[k] / turn);
  return e;
}

DevelopedViewStack developed_view_stack(const Stack3& jacobians, MatrixIn origins, MatrixIn axes,
                                        IntIn slots, IntIn kinds, VectorIn radii,
                                        VectorIn previous, bool unwrap) {
  const Index dim = slots.size(), n = jacobians.cols, frames = origins.rows();
  const bool rows_wanted = jacobians.count > 0;
  require(origins.cols() == 3 && axes.cols() == 3 && axes.rows() == frames,
          "developed_view_stack: origins and axes must be (F, 3)");
  require(kinds.size() == dim && radii.size() == dim,
          "developed_view_stack: slots, kinds and radii must have the same size");
  require(!unwrap || previous.size() >= dim, "developed_view_stack: previous is too short");
  require(rows_wanted ? jacobians.rows == 6 : n == 0,
          "developed_view_stack: jacobians must be (F, 6, n) or (0, 6, 0)");
  for (Index k = 0; k < dim; ++k) {
    if (slots[k] < 0 || slots[k] >= frames || (rows_wanted && slots[k] >= jacobians.count))
      throw std::out_of_range("developed_view_stack: slot out of range");
    if (kinds[k] < 0 || kinds[k] > 4)
      throw std::out_of_range("developed_view_stack: kind out of range");
  }
  DevelopedViewStack out{0, Vector::Zero(dim), Matrix::Zero(dim, n)};
  Eigen::Matrix<double, 5, 1> values = Eigen::Matrix<double, 5, 1>::Zero();
  Eigen::Matrix<double, 5, 6, Eigen::RowMajor> rows = decltype(rows)::Zero();
  // the frame in values and rows, and whether they hold its alpha and its tilt
  Index done = -1;
  double done_radius = 0.0;
  bool done_heading = false, done_tilt = false;
  for (Index k = 0; k < dim; ++k) {
    const Index f = slots[k], kind = kinds[k];
    const bool heading = kind == 3;  // alpha, with its radial-axis singularity
    const bool tilt = kind >= 3;  // cheap and never singular: with any axis coordinate
    if (f != done || radii[k] != done_radius || (heading && !done_heading) ||
        (tilt && !done_tilt)) {
      rows.setZero();
      const int status =
          frame_kernel(origins(f, 0), origins(f, 1), origins(f, 2), axes(f, 0), axes(f, 1),
                       axes(f, 2), radii[k], heading, tilt, rows_wanted, values, rows);
      if (status) {
        out.status = status;
        return out;
      }
      done = f;
      done_radius = radii[k];
      done_heading = heading;
      done_tilt = tilt;
    }
    double value = values[kind];
    if (kind == 0 && unwrap) {
      const double period = 2.0 * M_PI * radii[k];
      value += period * py_round((previous[k] - value) / period);
    }
    out.state[k] = value;
    for (Index col = 0; col < n; ++col) {
      double total = 0.0;
      for (Index r = 0; r < 6; ++r) total += rows(kind, r) * jacobians(f, r, col);
      out.jac(k, col) = total;
    }
  }
  return out;
}

void lwa_jacobians(StridedMatrixIn joint_jacobians, BoolMatrixIn support, MatrixIn origins,
                   Matrix& out) {
  const Index count = origins.rows(), n = joint_jacobians.cols();
  require(joint_jacobians.rows() == 6, "lwa_jacobians: joint_jacobians must be (6, nv)");
  require(origins.cols() == 3, "lwa_jacobians: origins must be (F, 3)");
  require(support.rows() == count && support.cols() == n, "lwa_jacobians: support must be (F, nv)");
  if (out.rows() != count * 6 || out.cols() != n) out.setZero(count * 6, n);
  for (Index i = 0; i < count; ++i) {
    const double x = origins(i, 0), y = origins(i, 1), z = origins(i, 2);
    for (Index col = 0; col < n; ++col) {
      if (support(i, col)) {
        const auto v = joint_jacobians.col(col).head<3>();
        const auto w = joint_jacobians.col(col).tail<3>();
        out(6 * i + 0, col) = v[0] + w[1] * z - w[2] * y;
        out(6 * i + 1, col) = v[1] + w[2] * x - w[0] * z;
        out(6 * i + 2, col) = v[2] + w[0] * y - w[1] * x;
        out(6 * i + 3, col) = w[0];
        out(6 * i + 4, col) = w[1];
        out(6 * i + 5, col) = w[2];
      }
    }
  }
}

}  // namespace robin

namespace {

// A (count * rows, cols) row-major matrix handed to numpy as (count, rows, cols), no copy.
nb::ndarray<nb::numpy, double, nb::ndim<3>> as_array3(robin::Matrix&& matrix, size_t rows) {
  auto* owned = new robin::Matrix(std::move(matrix));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<robin::Matrix*>(p); });
  const size_t count = rows ? size_t(owned->rows()) / rows : 0;
  return nb::ndarray<nb::numpy, double, nb::ndim<3>>(
      owned->data(), {count, rows, size_t(owned->cols())}, owner);
}

}  // namespace

void bind_developed_view(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.def("frame_kernel", &frame_kernel, arg("x"), arg("y"), arg("oz"), arg("zx"), arg("zy"),
        arg("s"), arg("radius"), arg("heading"), arg("tilt"), arg("rows"), arg("f"), arg("m"),
        "Writes F (5,) into f and, with rows, M (5, 6) into m (eq. 19-21); returns the status "
        "(0, ON_AXIS = 1, RADIAL_AXIS = 2).");
  m.def("developed_view_error", &developed_view_error, arg("reference"), arg("state"),
        arg("kinds"), "reference - state (dim,), alpha (kind 3) wrapped to [-pi, pi].");
  m.def(
      "developed_view_stack",
      [](Array3In jacobians, MatrixIn origins, MatrixIn axes, IntIn slots, IntIn kinds,
         VectorIn radii, VectorIn previous, bool unwrap) {
        DevelopedViewStack s = developed_view_stack(stack_view(jacobians), origins, axes, slots,
                                                    kinds, radii, previous, unwrap);
        return std::make_tuple(s.status, std::move(s.state), std::move(s.jac));
      },
      arg("jacobians"), arg("origins"), arg("axes"), arg("slots"), arg("kinds"), arg("radii"),
      arg("previous"), arg("unwrap"),
      "Stacked developed-view coordinates: (status, state (dim,), jacobian (dim, n)).");
  m.def(
      "lwa_jacobians",
      [](StridedMatrixIn joint_jacobians, BoolMatrixIn support, MatrixIn origins) {
        Matrix out;
        lwa_jacobians(joint_jacobians, support, origins, out);
        return as_array3(std::move(out), 6);
      },
      arg("joint_jacobians"), arg("support"), arg("origins"),
      "LOCAL_WORLD_ALIGNED frame Jacobians (F, 6, nv) from data.J (6, nv).");
}
