// The compiled JOG step of a stack of developed-view tasks (robin_pin/jog.py): input checks,
// developed view and its Jacobian (eq. 19-21), error with the held coordinates, objective
// gradient (eq. 23-30), damped weighted solve within the limits (eq. 11), and one Newton
// correction at the next configuration.
#include <cmath>
#include <limits>

#include "common.hpp"
#include "developed_view.hpp"
#include "objective.hpp"
#include "solver.hpp"

namespace robin {
namespace {

// Status codes beyond those of the developed view (ON_AXIS 1, RADIAL_AXIS 2)
constexpr int OVERFLOW_STATUS = 3, POINT_ON_AXIS = 4, BAD_INPUT = 5, CLIPPED = 6;
// Rows of JogController._joints
constexpr Eigen::Index LOWER = 0, UPPER = 1, VMAX = 2, VLIMIT = 3, MIDDLE = 4, HALF_RANGE2 = 5,
                       JUMP = 6, METRIC = 7;
constexpr double LIMIT_TOLERANCE = 1e-9;  // [rad] jog.LIMIT_TOLERANCE
constexpr double COMMAND_LIMIT = 1e6;     // jog.COMMAND_LIMIT

// A placement table (K, 12) of data.oMf read in place (any strides): rotation column-major
// (9), translation (3).
using Table = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;

// Origins and z axes (len(rows), 3) of the placements table[rows].
std::tuple<Matrix, Matrix> origins_and_axes(const Table& table, IntIn rows, Eigen::Index count) {
  auto view = table.view();
  Matrix origins(count, 3), axes(count, 3);
  for (Eigen::Index k = 0; k < count; ++k) {
    for (Eigen::Index c = 0; c < 3; ++c) {
      axes(k, c) = view(rows[k], 6 + c);  // the third column of the rotation
      origins(k, c) = view(rows[k], 9 + c);
    }
  }
  return {origins, axes};
}

}  // namespace

// q is within jump dt (n,) of last in every joint.
bool continues(VectorIn q, VectorIn last, VectorIn jump, double dt) {
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    if (std::abs(q[i] - last[i]) > jump[i] * dt) return false;
  }
  return true;
}

struct CheckedInputs {
  int status;      // 0, or BAD_INPUT: q or xdot not finite, q too far outside its limits
  Vector clipped;  // q clipped to the limits
  bool new_start;  // no last configuration, or a joint farther than the jump dt from it
};

CheckedInputs check_inputs(VectorIn q, VectorIn xdot, double tolerance, VectorIn last,
                           MatrixIn joints, double dt) {
  int status = 0;
  for (Eigen::Index k = 0; k < xdot.size(); ++k) {
    if (!std::isfinite(xdot[k])) status = BAD_INPUT;
  }
  Vector clipped = q;
  bool new_start = last.size() == 0;
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    const double lower = joints(LOWER, i), upper = joints(UPPER, i);
    if (!std::isfinite(q[i]) || q[i] < lower - tolerance || q[i] > upper + tolerance) {
      status = BAD_INPUT;
    }
    clipped[i] = std::min(std::max(q[i], lower), upper);
    if (!new_start && std::abs(clipped[i] - last[i]) > joints(JUMP, i) * dt) new_start = true;
  }
  return {status, clipped, new_start};
}

// What the plan found besides the in-place outputs (the Python tuple's scalars).
struct PlanResult {
  int status;
  Vector state, error, q_next;
  double sigma_min = 0.0, damping = 0.0, scale = 1.0, beta = 0.0, reach = 0.0;
  bool movable = false, any_limited = false;
  double shrink = 1.0;
};

// JogController._plan for a stack of developed-view tasks: see _developed_view_step.
PlanResult developed_view_step(
    VectorIn q, VectorIn xdot, double dt, VectorIn last, bool tracking, VectorIn target,
    bool held, double feedback_gain, double gain, double centring_gain, double threshold,
    double max_damping, VectorOut reference, VectorOut previous, BoolOut jogged,
    StridedMatrixIn joint_jacobians, BoolMatrixIn support, const Table& table, IntIn rows,
    IntIn slots, IntIn kinds, VectorIn radii, Eigen::Index first_point, double radius,
    double h_star, VectorIn k2, MatrixIn obstacles, MatrixIn weight, bool report_form,
    double link_scale, MatrixIn joints, BoolIn locked, MatrixOut out_jac, BoolOut out_limited,
    BoolOut out_free, MatrixOut out_inverse, VectorOut out_promised, VectorOut out_qdot) {
  PlanResult result;
  result.state = result.error = result.q_next = q;  // what a failed step returns
  const CheckedInputs checked = check_inputs(q, xdot, LIMIT_TOLERANCE, last, joints, dt);
  if (checked.status) {
    result.status = checked.status;
    return result;
  }
  if (checked.clipped != q) {
    result.status = CLIPPED;
    return result;
  }
  held = held && !checked.new_start;
  const auto [origins, axes] = origins_and_axes(table, rows, rows.size());
  const Matrix jacobians = lwa_jacobians(joint_jacobians, support, origins);
  const Stack3 stack = stack_view(jacobians, 6);
  const DevelopedViewStack view =
      developed_view_stack(stack, origins, axes, slots, kinds, radii, previous, held);
  if (view.status) {
    result.status = view.status;
    return result;
  }
  Vector ref;
  if (tracking) {
    ref = target;
  } else if (!held) {
    ref = view.state;
  } else {  // a coordinate released now is held where this step finds it (after its jog)
    ref = reference;
    for (Eigen::Index k = 0; k < ref.size(); ++k) {
      if (xdot[k] != 0.0 || jogged[k]) ref[k] = view.state[k];
    }
  }
  const Vector error = developed_view_error(ref, view.state, kinds);
  const Vector command = xdot + feedback_gain * error;
  double size = 0.0;  // max |command|, NaN when one is NaN (as numpy's max)
  for (Eigen::Index k = 0; k < command.size(); ++k) {
    const double value = std::abs(command[k]);
    if (std::isnan(value) || value > size) size = value;
    if (std::isnan(size)) break;
  }
  if (!std::isfinite(size)) {
    result.status = OVERFLOW_STATUS;
    result.state = view.state;
    result.error = error;
    return result;
  }
  const double shrink = size > COMMAND_LIMIT ? COMMAND_LIMIT / size : 1.0;
  Vector gradient;  // empty: no null-space term
  const Eigen::Index count = rows.size() - first_point;
  if (gain > 0.0 && count > 0) {
    const Stack3 points{jacobians.data() + first_point * 6 * jacobians.cols(), count, 6,
                        jacobians.cols()};
    const ObjectiveTerms terms = objective_kernel(origins.bottomRows(count), points, radius,
                                                  h_star, k2, obstacles, weight, report_form,
                                                  link_scale);
    if (terms.rho_min < SINGULAR_TOLERANCE) {  // a point on the pipe axis
      result.status = POINT_ON_AXIS;
      return result;
    }
    gradient = gain * terms.gradient;
  }
  if (centring_gain > 0.0) {
    const Vector centring = (-centring_gain * (q - joints.row(MIDDLE).transpose()).array() /
                             joints.row(HALF_RANGE2).transpose().array())
                                .matrix();
    gradient = gradient.size() == 0 ? centring : Vector(gradient + centring);
  }
  const Vector lower = joints.row(LOWER).transpose(), upper = joints.row(UPPER).transpose();
  const LimitedSolution solved =
      solve(q, view.jac, command * shrink, gradient, locked, lower, upper,
            joints.row(VMAX).transpose(), dt, threshold, max_damping,
            joints.row(METRIC).transpose());
  reference = ref;
  previous = view.state;
  for (Eigen::Index k = 0; k < jogged.size(); ++k) jogged[k] = xdot[k] != 0.0;
  out_jac = view.jac;
  out_limited = solved.limited;
  out_free = solved.free;
  out_inverse = solved.inverse;
  out_promised = solved.promised;
  out_qdot = solved.qdot;
  result.status = 0;
  result.state = view.state;
  result.error = error;
  result.q_next = solved.q_next;
  result.sigma_min = solved.sigma_min;
  result.damping = solved.damping;
  result.scale = solved.scale;
  result.beta = solved.beta;
  result.reach = solved.reach;
  result.movable = solved.movable;
  result.any_limited = solved.any_limited;
  result.shrink = shrink;
  return result;
}

// One correction of a developed-view stack: the residual is the promised task motion minus
// the motion from states to the coordinates now. Returns the developed-view status, the
// configuration, (it - q) / dt and whether to correct again.
std::tuple<int, Vector, Vector, bool> developed_view_correction(
    VectorIn states, VectorIn q_next, VectorIn q, MatrixIn jac, BoolIn free, MatrixIn inverse,
    VectorIn promised, double dt, double reach, const Table& table, IntIn rows, IntIn slots,
    IntIn kinds, VectorIn radii, MatrixIn joints) {
  const auto [origins, axes] = origins_and_axes(table, rows, slots.maxCoeff() + 1);
  const Stack3 none{nullptr, 0, 6, 0};
  const DevelopedViewStack moved =
      developed_view_stack(none, origins, axes, slots, kinds, radii, states, true);
  if (moved.status) return {moved.status, q_next, q_next, false};
  const Vector residual = promised + developed_view_error(states, moved.state, kinds);
  const auto [corrected, again] =
      correction(q, q_next, jac, free, inverse, residual, joints.row(LOWER).transpose(),
                 joints.row(UPPER).transpose(), joints.row(VLIMIT).transpose(), dt, reach,
                 joints.row(METRIC).transpose());
  return {0, corrected, (corrected - q) / dt, again};
}

}  // namespace robin

void bind_jog(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.def("_continues", &continues, arg("q"), arg("last"), arg("jump"), arg("dt"),
        "q is within jump dt (n,) of last in every joint.");
  m.def(
      "_check_inputs",
      [](VectorIn q, VectorIn xdot, double tolerance, VectorIn last, MatrixIn joints, double dt) {
        CheckedInputs c = check_inputs(q, xdot, tolerance, last, joints, dt);
        return std::make_tuple(c.status, std::move(c.clipped), c.new_start);
      },
      arg("q"), arg("xdot"), arg("tolerance"), arg("last"), arg("joints"), arg("dt"),
      "(status, q clipped to the limits, new start) of a step's inputs.");
  m.def(
      "_developed_view_step",
      [](VectorIn q, VectorIn xdot, double dt, VectorIn last, bool tracking, VectorIn target,
         bool held, double feedback_gain, double gain, double centring_gain, double threshold,
         double max_damping, VectorOut reference, VectorOut previous, BoolOut jogged,
         StridedMatrixIn joint_jacobians, BoolMatrixIn support, const Table& table, IntIn rows,
         IntIn slots, IntIn kinds, VectorIn radii, Eigen::Index first_point, double radius,
         double h_star, VectorIn k2, MatrixIn obstacles, MatrixIn weight, bool report_form,
         double link_scale, MatrixIn joints, BoolIn locked, MatrixOut out_jac,
         BoolOut out_limited, BoolOut out_free, MatrixOut out_inverse, VectorOut out_promised,
         VectorOut out_qdot) {
        PlanResult r = developed_view_step(
            q, xdot, dt, last, tracking, target, held, feedback_gain, gain, centring_gain,
            threshold, max_damping, reference, previous, jogged, joint_jacobians, support,
            table, rows, slots, kinds, radii, first_point, radius, h_star, k2, obstacles,
            weight, report_form, link_scale, joints, locked, out_jac, out_limited, out_free,
            out_inverse, out_promised, out_qdot);
        return std::make_tuple(r.status, std::move(r.state), std::move(r.error),
                               std::move(r.q_next), r.sigma_min, r.damping, r.scale, r.beta,
                               r.reach, r.movable, r.any_limited, r.shrink);
      },
      "JogController._plan of a developed-view stack (see jog.py).");
  m.def("_developed_view_correction", &developed_view_correction,
        "One Newton correction of a developed-view stack.");
}
