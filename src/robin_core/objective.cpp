// The null-space objective (eq. 22-30, plus w4), loop for loop as the numba kernels it
// replaces.
#include "objective.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace robin {
namespace {

using Index = Eigen::Index;

}  // namespace

std::tuple<double, double, double> inlet_distance2(double dl, double dz, double radius,
                                                   double period) {
  const double half = 0.5 * period;
  const double u = (py_mod(dl + half, period) - half) / radius;
  const double c = std::cos(u);
  if (c < 0.0) return {dz * dz + radius * radius, 0.0, dz};
  const double sn = std::sin(u);
  return {dz * dz + radius * radius * sn * sn, radius * sn * c, dz};
}

double inlet_segment_minimum(double al, double az, double sl, double sz, double radius,
                             double period) {
  const int samples = 33;
  int best = 0;
  double best_value = std::numeric_limits<double>::infinity();
  for (int n = 0; n < samples; ++n) {
    const double k = double(n) / (samples - 1);
    const double value = std::get<0>(inlet_distance2(al + k * sl, az + k * sz, radius, period));
    if (value < best_value) {
      best = n;
      best_value = value;
    }
  }
  double lo = double(std::max(best - 1, 0)) / (samples - 1);
  double hi = double(std::min(best + 1, samples - 1)) / (samples - 1);
  double k = double(best) / (samples - 1);
  const double half = 0.5 * period;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const auto at = inlet_distance2(al + k * sl, az + k * sz, radius, period);
    const double slope = 2.0 * (std::get<1>(at) * sl + std::get<2>(at) * sz);
    const double u = (py_mod(al + k * sl + half, period) - half) / radius;
    double curvature = 2.0 * sz * sz;
    if (std::cos(u) >= 0.0) curvature += 2.0 * sl * sl * std::cos(2.0 * u);
    if (slope > 0.0)
      hi = k;
    else if (slope < 0.0)
      lo = k;
    else
      break;
    double next = curvature > 0.0 ? k - slope / curvature : 0.5 * (lo + hi);
    if (!(lo < next && next < hi)) next = 0.5 * (lo + hi);
    if (std::abs(next - k) < 1e-15) break;
    k = next;
  }
  const double value = std::get<0>(inlet_distance2(al + k * sl, az + k * sz, radius, period));
  for (const double end : {0.0, 1.0})  // an end point is the point term's business
    if (std::get<0>(inlet_distance2(al + end * sl, az + end * sz, radius, period)) < value)
      return end;
  return k;
}

ObjectiveTerms objective_kernel(MatrixIn origins, const Stack3& jac, double radius,
                                double h_star, VectorIn k2, MatrixIn obstacles, MatrixIn weight,
                                bool report_form, double link_scale) {
  const Index count = origins.rows(), m = obstacles.rows(), n = jac.cols;
  require(count > 0, "objective_kernel: no points");
  require(origins.cols() == 3, "objective_kernel: origins must be (P, 3)");
  require(k2.size() >= count, "objective_kernel: k2 must have one entry per point");
  require(obstacles.cols() == 6, "objective_kernel: obstacles must be (m, 6)");
  require(m == 0 || (weight.rows() == m && weight.cols() == 2 * count - 1),
          "objective_kernel: weight must be (m, 2 P - 1)");
  require(n == 0 || (jac.count >= count && jac.rows >= 3),
          "objective_kernel: jac must be (P, 3 or 6, n) or (0, 3, 0)");
  ObjectiveTerms out;
  out.points.resize(count, 3);
  Vector rho(count);
  Matrix dw = Matrix::Zero(count, 3);  // dw / d(l, z, h) of each point
  out.w2 = 0.0;
  for (Index i = 0; i < count; ++i) {
    const double x = origins(i, 0), y = origins(i, 1);
    rho[i] = std::sqrt(x * x + y * y);
    out.points(i, 0) = radius * std::atan2(y, x);
    out.points(i, 1) = origins(i, 2);
    out.points(i, 2) = rho[i] - radius;
    const double dh = h_star - out.points(i, 2);
    dw(i, 2) = k2[i] * dh;
    out.w2 -= 0.5 * k2[i] * dh * dh;
  }
  const double period = 2.0 * M_PI * radius;
  const double half = 0.5 * period;
  out.w1 = Vector::Zero(m);
  out.w3 = Vector::Zero(m);
  out.d2 = Matrix::Zero(m, 2 * count - 1);
  const Matrix& points = out.points;
  for (Index j = 0; j < m; ++j) {
    for (Index i = 0; i < 2 * count - 1; ++i) {
      const Index a = i < count ? i : i - count;  // the point, or the first point of the link
      const double al = py_mod(points(a, 0) - obstacles(j, 0) + half, period) - half;
      const double az = points(a, 1) - obstacles(j, 1);
      double k = 0.0, sl = 0.0, sz = 0.0;
      if (i >= count) {  // link a -> a + 1, its end written next to its start
        sl = py_mod(points(a + 1, 0) - points(a, 0) + half, period) - half;
        sz = points(a + 1, 1) - points(a, 1);
        const double seg2 = sl * sl + sz * sz;
        if (seg2 > 0.0) k = -(al * sl + az * sz) / seg2;
      }
      double kc, dd, cl, cz;
      bool inside;
      if (obstacles(j, 5) != 0.0) {  // an inlet: the minimiser of s^2 on a link, interior only
        if (i >= count) k = inlet_segment_minimum(al, az, sl, sz, radius, period);
        kc = k;
        std::tie(dd, cl, cz) = inlet_distance2(al + k * sl, az + k * sz, radius, period);
        inside = i < count || (0.0 < k && k < 1.0);
      } else {
        kc = py_min(py_max(k, 0.0), 1.0);
        cl = al + kc * sl;  // the closest point relative to S_j
        cz = az + kc * sz;
        dd = cl * cl + cz * cz;  // and (cl, cz) = grad(d^2) / 2
        inside = 0.0 <= k && k <= 1.0;
      }
      out.d2(j, i) = dd;
      if (dd >= obstacles(j, 2) || !inside) continue;
      double f, fp;
      if (report_form) {
        f = dd - obstacles(j, 3);
        fp = 1.0;
      } else {
        const double gap = obstacles(j, 2) - dd;
        f = -gap * gap / obstacles(j, 4);
        fp = 2.0 * gap / obstacles(j, 4);
      }
      const double c = weight(j, i) * fp;
      if (i < count) {
        out.w1[j] += 0.5 * weight(j, i) * f;
        dw(a, 0) += c * cl;
        dw(a, 1) += c * cz;
      } else {
        out.w3[j] += 0.5 * weight(j, i) * f;
        dw(a, 0) += c * (1.0 - kc) * cl;
        dw(a, 1) += c * (1.0 - kc) * cz;
        dw(a + 1, 0) += c * kc * cl;
        dw(a + 1, 1) += c * kc * cz;
      }
    }
  }
  out.gradient = Vector::Zero(n);
  Vector& grad = out.gradient;
  out.w4 = 0.0;
  out.link_heights.resize(count - 1);
  for (Index i = 0; i + 1 < count; ++i) {  // w4: the lowest point of link i, closed form
    const double ax = origins(i, 0), ay = origins(i, 1);
    const double vx = origins(i + 1, 0) - ax, vy = origins(i + 1, 1) - ay;
    const double v2 = vx * vx + vy * vy;
    const double t = v2 > 0.0 ? py_min(py_max(-(ax * vx + ay * vy) / v2, 0.0), 1.0) : 0.0;
    const double px = ax + t * vx, py = ay + t * vy;
    const double rho_link = std::sqrt(px * px + py * py);
    out.link_heights[i] = rho_link - radius;
    const double low = py_min(out.link_heights[i] - h_star, 0.0);
    if (low == 0.0 || rho_link < SINGULAR_TOLERANCE || link_scale == 0.0) continue;
    out.w4 -= 0.5 * link_scale * k2[i] * low * low;
    const double c = -link_scale * k2[i] * low / rho_link;  // dw4 / d(point), radially
    for (Index col = 0; col < n; ++col) {
      grad[col] += c * (1.0 - t) * (px * jac(i, 0, col) + py * jac(i, 1, col));
      grad[col] += c * t * (px * jac(i + 1, 0, col) + py * jac(i + 1, 1, col));
    }
  }
  // rho.min() as numpy: NaN propagates
  double rho_min = rho[0];
  for (Index i = 1; i < count && !std::isnan(rho_min); ++i)
    if (std::isnan(rho[i]) || rho[i] < rho_min) rho_min = rho[i];
  out.rho_min = rho_min;
  // a point on the pipe axis: no chain rule (the caller raises)
  const Index chained = rho_min < SINGULAR_TOLERANCE ? 0 : n;
  for (Index i = 0; i < (chained > 0 ? count : 0); ++i) {  // through d(l, z, h)/dO (eq. 29)
    const double x = origins(i, 0), y = origins(i, 1);
    const double gl = dw(i, 0) * radius / (rho[i] * rho[i]), gh = dw(i, 2) / rho[i];
    const double cx = x * gh - y * gl, cy = y * gh + x * gl, cz = dw(i, 1);
    for (Index col = 0; col < chained; ++col)
      grad[col] += cx * jac(i, 0, col) + cy * jac(i, 1, col) + cz * jac(i, 2, col);
  }
  return out;
}

}  // namespace robin

void bind_objective(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.def(
      "objective_kernel",
      [](MatrixIn origins, Array3In jac, double radius, double h_star, VectorIn k2,
         MatrixIn obstacles, MatrixIn weight, bool report_form, double link_scale) {
        ObjectiveTerms t = objective_kernel(origins, stack_view(jac), radius, h_star, k2,
                                            obstacles, weight, report_form, link_scale);
        return std::make_tuple(std::move(t.points), t.rho_min, std::move(t.w1), t.w2,
                               std::move(t.w3), std::move(t.d2), std::move(t.gradient), t.w4,
                               std::move(t.link_heights));
      },
      arg("origins"), arg("jac"), arg("radius"), arg("h_star"), arg("k2"), arg("obstacles"),
      arg("weight"), arg("report_form"), arg("link_scale"),
      "(points, rho_min, w1, w2, w3, d2, gradient, w4, link_heights) of w (eq. 23-30).");
}
