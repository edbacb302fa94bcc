// The JOG plan of a stack of developed-view tasks and its Newton correction (jog.hpp), and
// their Python bindings for JogController's general path.
#include "jog.hpp"

#include "developed_view.hpp"
#include "objective.hpp"

namespace robin {
namespace {

// Status, q clipped to the limits, and whether this is a new start (no last configuration,
// or a joint farther than the jump dt from it); status BAD_INPUT when q or xdot is not
// finite or q is farther than tolerance outside its limits.
std::tuple<int, Vector, bool> check_inputs(VectorIn q, VectorIn xdot, double tolerance,
                                           VectorIn last, MatrixIn joints, double dt) {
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

// A placement table (K, 12) of data.oMf read in place (any strides): rotation column-major
// (9), translation (3).
using Table = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;

// Origins and z axes (count, 3) of the placements table[rows[:count]].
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

bool continues(VectorIn q, VectorIn last, VectorIn jump, double dt) {
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    if (std::abs(q[i] - last[i]) > jump[i] * dt) return false;
  }
  return true;
}

Plan plan(const PlanSetup& setup, VectorIn q, VectorIn xdot, double dt, bool tracking,
          VectorIn target, const Held& held, const PlanGains& gains, MatrixIn origins,
          MatrixIn axes, StridedMatrixIn joint_jacobians, Matrix& jacobians) {
  Plan result;
  const MatrixIn joints = setup.joints;
  const auto [status, clipped, new_start] =
      check_inputs(q, xdot, LIMIT_TOLERANCE, held.last_q, joints, dt);
  if (status) {
    result.status = status;
    return result;
  }
  if (clipped != q) {  // the caller clips q first
    result.status = CLIPPED;
    return result;
  }
  const bool is_held = held.held && !new_start;
  lwa_jacobians(joint_jacobians, setup.support, origins, jacobians);
  DevelopedViewStack view = developed_view_stack(stack_view(jacobians, 6), origins, axes,
                                                 setup.slots, setup.kinds, setup.radii,
                                                 held.previous, is_held);
  if (view.status) {
    result.status = view.status;
    return result;
  }
  if (tracking) {
    result.reference = target;
  } else if (!is_held) {
    result.reference = view.state;
  } else {  // a coordinate released now is held where this step finds it (after its jog)
    result.reference = held.reference;
    for (Eigen::Index k = 0; k < xdot.size(); ++k) {
      if (xdot[k] != 0.0 || held.jogged[k]) result.reference[k] = view.state[k];
    }
  }
  result.error = developed_view_error(result.reference, view.state, setup.kinds);
  result.state = std::move(view.state);
  const Vector command = xdot + gains.feedback * result.error;
  double size = 0.0;  // max |command|, NaN when one is NaN (as numpy's max)
  for (Eigen::Index k = 0; k < command.size() && !std::isnan(size); ++k) {
    const double value = std::abs(command[k]);
    if (std::isnan(value) || value > size) size = value;
  }
  if (!std::isfinite(size)) {
    result.status = OVERFLOW_STATUS;
    return result;
  }
  result.shrink = size > COMMAND_LIMIT ? COMMAND_LIMIT / size : 1.0;
  Vector gradient;  // empty: no null-space term
  const Eigen::Index count = origins.rows() - setup.first_point;
  if (gains.null_space > 0.0 && count > 0) {
    const Stack3 points{jacobians.data() + setup.first_point * 6 * jacobians.cols(), count, 6,
                        jacobians.cols()};
    const ObjectiveTerms terms = objective_kernel(
        origins.bottomRows(count), points, setup.radius, setup.h_star, setup.k2,
        setup.obstacles, setup.weight, setup.report_form, setup.link_scale);
    if (terms.rho_min < SINGULAR_TOLERANCE) {  // a point on the pipe axis
      result.status = POINT_ON_AXIS;
      return result;
    }
    gradient = gains.null_space * terms.gradient;
  }
  if (gains.centring > 0.0) {
    const Vector centring = (-gains.centring * (q - joints.row(MIDDLE).transpose()).array() /
                             joints.row(HALF_RANGE2).transpose().array())
                                .matrix();
    gradient = gradient.size() == 0 ? centring : Vector(gradient + centring);
  }
  result.solved = solve(q, view.jac, command * result.shrink, gradient, setup.locked,
                        joints.row(LOWER).transpose(), joints.row(UPPER).transpose(),
                        joints.row(VMAX).transpose(), dt, gains.threshold, gains.max_damping,
                        joints.row(METRIC).transpose());
  result.jac = std::move(view.jac);
  result.jogged.resize(xdot.size());
  for (Eigen::Index k = 0; k < xdot.size(); ++k) result.jogged[k] = xdot[k] != 0.0;
  return result;
}

std::tuple<int, Vector, bool> correct(const PlanSetup& setup, VectorIn states, VectorIn q_next,
                                      VectorIn q, const Plan& plan, double dt, MatrixIn origins,
                                      MatrixIn axes) {
  const Stack3 none{nullptr, 0, 6, 0};
  const DevelopedViewStack moved = developed_view_stack(none, origins, axes, setup.slots,
                                                        setup.kinds, setup.radii, states, true);
  if (moved.status) return {moved.status, q_next, false};
  const Vector residual =
      plan.solved.promised + developed_view_error(states, moved.state, setup.kinds);
  const MatrixIn joints = setup.joints;
  const auto [corrected, again] =
      correction(q, q_next, plan.jac, plan.solved.free, plan.solved.inverse, residual,
                 joints.row(LOWER).transpose(), joints.row(UPPER).transpose(),
                 joints.row(VLIMIT).transpose(), dt, plan.solved.reach,
                 joints.row(METRIC).transpose());
  return {0, corrected, again};
}

}  // namespace robin

void bind_jog(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.def("_continues", &continues, arg("q"), arg("last"), arg("jump"), arg("dt"),
        "q is within jump dt (n,) of last in every joint.");
  m.def("_check_inputs", &check_inputs, arg("q"), arg("xdot"), arg("tolerance"), arg("last"),
        arg("joints"), arg("dt"), "(status, q clipped to the limits, new start) of a step.");
  m.def(
      "_developed_view_step",
      [](VectorIn q, VectorIn xdot, double dt, VectorIn last, bool tracking, VectorIn target,
         bool held, double feedback_gain, double gain, double centring_gain, double threshold,
         double max_damping, VectorOut reference, VectorOut previous, BoolOut jogged,
         StridedMatrixIn joint_jacobians, const BoolMatrix& support, const Table& table,
         IntIn rows, const IntVector& slots, const IntVector& kinds, const Vector& radii,
         Eigen::Index first_point, double radius, double h_star, const Vector& k2,
         const Matrix& obstacles, const Matrix& weight, bool report_form, double link_scale,
         const Matrix& joints, const BoolVector& locked, MatrixOut out_jac,
         BoolOut out_limited, BoolOut out_free, MatrixOut out_inverse, VectorOut out_promised,
         VectorOut out_qdot) {
        const PlanSetup setup{slots,  kinds,     radii,       first_point, support,
                              radius, h_star,    k2,          obstacles,   weight,
                              report_form, link_scale, joints, locked};
        const auto [origins, axes] = origins_and_axes(table, rows, rows.size());
        Matrix jacobians;
        const Plan r = plan(setup, q, xdot, dt, tracking, target,
                            Held{reference, previous, jogged, held, last},
                            PlanGains{feedback_gain, gain, centring_gain, threshold, max_damping},
                            origins, axes, joint_jacobians, jacobians);
        const LimitedSolution& s = r.solved;
        if (r.status == 0) {  // the kept and work arrays, in place
          reference = r.reference;
          previous = r.state;
          jogged = r.jogged;
          out_jac = r.jac;
          out_limited = s.limited;
          out_free = s.free;
          out_inverse = s.inverse;
          out_promised = s.promised;
          out_qdot = s.qdot;
          return nb::make_tuple(0, r.state, r.error, s.q_next, s.sigma_min, s.damping, s.scale,
                                s.beta, s.reach, s.movable, s.any_limited, r.shrink);
        }
        const bool overflow = r.status == OVERFLOW_STATUS;  // state and error are set
        return nb::make_tuple(r.status, overflow ? r.state : Vector(q),
                              overflow ? r.error : Vector(q), Vector(q), 0.0, 0.0, 1.0, 0.0,
                              0.0, false, false, 1.0);
      },
      "JogController._plan of a developed-view stack: (status, x, error, q_next, sigma_min, "
      "damping, scale, beta, reach, movable, any_limited, shrink); writes the kept and work "
      "arrays on success.");
  m.def(
      "_developed_view_correction",
      [](VectorIn states, VectorIn q_next, VectorIn q, const Matrix& jac, const BoolVector& free,
         const Matrix& inverse, const Vector& promised, double dt, double reach,
         const Table& table, IntIn rows, const IntVector& slots, const IntVector& kinds,
         const Vector& radii, const Matrix& joints) {
        const PlanSetup setup{slots, kinds, radii, 0, {}, 0.0, 0.0, {}, {}, {}, false, 0.0,
                              joints, {}};
        Plan fixed;
        fixed.jac = jac;
        fixed.solved.free = free;
        fixed.solved.inverse = inverse;
        fixed.solved.promised = promised;
        fixed.solved.reach = reach;
        const auto [origins, axes] = origins_and_axes(table, rows, slots.maxCoeff() + 1);
        const auto [status, corrected, again] =
            correct(setup, states, q_next, q, fixed, dt, origins, axes);
        return std::make_tuple(status, corrected, Vector((corrected - q) / dt), again);
      },
      "One Newton correction of a developed-view stack: (status, q, (q - q0) / dt, again).");
}
