// The 3D safety layer's resolution of a step (resolution.hpp) and its Python bindings.
#include "resolution.hpp"

#include <optional>

#include "safety.hpp"

namespace robin {
namespace {

// qdot meets the dampers A qdot >= bound and the velocity limits and keeps q within its
// limits over dt (safety._feasible).
bool feasible(const Vector& qdot, const Matrix& A, const Vector& bound, VectorIn q,
              const Limits& limits, double dt) {
  if (A.rows() && ((A * qdot).array() < bound.array() - RATE_TOLERANCE).any()) return false;
  if ((qdot.array().abs() > limits.vmax.array() * (1 + 1e-9)).any()) return false;
  const Vector step = q + qdot * dt;
  return !((step.array() > limits.upper.array() + 1e-12).any() ||
           (step.array() < limits.lower.array() - 1e-12).any());
}

// qdot + N y, the least change in the null space that meets every damper (Hildreth, lam
// warm-started and updated), or nothing (safety._null_fix).
std::optional<Vector> null_fix(const Vector& qdot, const Matrix& N, const Matrix& A,
                               const Vector& bound, Vector& lam) {
  const Matrix G = A * N;
  const Vector need = bound - A * qdot;
  const Vector delta = least_change(G, need, lam);
  Vector current = qdot + N * delta;
  if (((A * current).array() < bound.array() - 1e-7).any()) return std::nullopt;
  return current;
}

}  // namespace

// What the safety layer makes of a planned qdot that violates a damper: the safe qdot, the
// task share s kept and the binding damper (-1: none) (safety._resolve: the least
// null-space change of qdot, then of its task part, then the largest share of the task part
// the null space makes safe, then the task part alone scaled to the dampers, then a halt).
std::tuple<Vector, double, Eigen::Index> resolve(const Vector& qdot, const Matrix& jac,
                                                 const BoolVector& free, const Matrix& A,
                                                 const Vector& bound, VectorIn q,
                                                 const Limits& limits, double dt) {
  const Matrix N = null_projector(jac, free);
  const Vector task = qdot - N * qdot;
  Eigen::Index binding = 0;
  (A * qdot - bound).minCoeff(&binding);
  Vector lam = Vector::Zero(A.rows());
  auto attempt = [&](const Vector& base) -> std::optional<Vector> {
    std::optional<Vector> candidate = null_fix(base, N, A, bound, lam);
    if (candidate && feasible(*candidate, A, bound, q, limits, dt)) return candidate;
    return std::nullopt;
  };
  for (const Vector* base : {&qdot, &task}) {
    if (auto best = attempt(*base)) return {*best, 1.0, -1};
  }
  if (auto best = attempt(0.0 * task)) {
    double lo = 0.0, hi = 1.0;
    while (hi - lo > BISECTION_TOLERANCE) {
      const double middle = 0.5 * (lo + hi);
      if (auto candidate = attempt(middle * task)) {
        best = candidate;
        lo = middle;
      } else {
        hi = middle;
      }
    }
    return {*best, lo, binding};
  }
  double scale = 1.0;  // the null space cannot keep clear: the task motion alone, scaled
  const Vector rates = A * task;
  for (Eigen::Index r = 0; r < rates.size(); ++r) {
    if (rates[r] < bound[r] - RATE_TOLERANCE)
      scale = rates[r] < 0.0 ? py_min(scale, bound[r] / rates[r]) : 0.0;
  }
  scale = py_max(scale, 0.0);
  if (feasible(scale * task, A, bound, q, limits, dt)) return {scale * task, scale, binding};
  return {Vector::Zero(qdot.size()), 0.0, binding};
}

// qdot within the joint acceleration limits of previous over dt, the task keeping priority
// (SafetyLayer.limit_acceleration); whether it was shortened.
bool limit_acceleration(Vector& qdot, VectorIn previous, double dt, const Matrix& jac,
                        const BoolVector& free, VectorIn vmax, VectorIn acceleration) {
  if (previous.size() == 0) return false;  // a new start: the velocity is unknown
  const double over = excess(qdot, previous, acceleration, dt);
  if (over <= 1.0) return false;
  const Vector change = qdot - previous;
  const Vector null = null_projector(jac, free) * change;
  const Vector task = change - null;
  const double task_over = excess(previous + task, previous, acceleration, dt);
  Vector out;
  if (task_over > 1.0) {  // the task's change alone is too large: shorten it, no null
    out = previous + task / task_over;
  } else {
    double share = std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < null.size(); ++i) {
      if (std::abs(null[i]) > 0.0)
        share = py_min(share, (acceleration[i] * dt - std::abs(task[i])) / std::abs(null[i]));
    }
    out = previous + task + py_min(1.0, share) * null;
  }
  if ((out.array().abs() > vmax.array()).any()) out = previous + change / over;
  qdot = out;
  return true;
}

}  // namespace robin

void bind_resolution(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.attr("BISECTION_TOLERANCE") = BISECTION_TOLERANCE;
  m.attr("RATE_TOLERANCE") = RATE_TOLERANCE;
  m.def(
      "_resolve",
      [](const Vector& qdot, const Matrix& jac, const BoolVector& free, const Matrix& A,
         const Vector& bound, VectorIn q, MatrixIn limits, double dt) {
        require(limits.rows() == 3 && limits.cols() == q.size(), "_resolve: limits (3, n)");
        const Vector lower = limits.row(0), upper = limits.row(1), vmax = limits.row(2);
        return resolve(qdot, jac, free, A, bound, q, Limits{lower, upper, vmax}, dt);
      },
      arg("qdot"), arg("jac"), arg("free"), arg("A"), arg("bound"), arg("q"), arg("limits"),
      arg("dt"),
      "(safe qdot, task share s, binding damper row or -1) of a qdot that violates a damper; "
      "limits (3, n): lower, upper, velocity.");
  m.def(
      "_limit_acceleration",
      [](Vector qdot, VectorIn previous, double dt, const Matrix& jac, const BoolVector& free,
         VectorIn vmax, VectorIn acceleration) {
        const bool shortened =
            limit_acceleration(qdot, previous, dt, jac, free, vmax, acceleration);
        return std::make_tuple(qdot, shortened);
      },
      arg("qdot"), arg("previous"), arg("dt"), arg("jac"), arg("free"), arg("vmax"),
      arg("acceleration"),
      "(qdot within the joint acceleration limits of previous over dt, shortened).");
}
