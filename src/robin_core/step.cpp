// The whole JOG step of a developed-view stack in one call (JogController's fast path):
// Pinocchio's kinematics, the plan (jog.hpp), the 3D safety layer (dampers, the least
// null-space change, the task share by bisection, the halt), the Newton corrector and the
// joint acceleration limits, as robin_pin/jog/general.py and robin_pin/safety/ do them step
// by step in their general path. The controller's held state stays in its numpy arrays (the
// kept reference, state and jogged coordinates; the safety layer's pair state, distances
// and motion), which this core reads and writes in place; each successful step's result
// goes into the output arrays (set_outputs).
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/serialization/model.hpp>

#include <nanobind/stl/optional.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/string.h>
#include <optional>

#include "jog.hpp"
#include "resolution.hpp"
#include "safety.hpp"

namespace robin {

constexpr int NON_FINITE = 7;  // the step's result is not finite
constexpr int CORRECTOR_ITERATIONS = 3;  // Newton corrections of one step at most

namespace {


using Model = pinocchio::Model;
using Data = pinocchio::Data;
// A numpy array the controller owns and this core writes (C order, float64 or int64/bool).
using Shared = nb::ndarray<double, nb::c_contig, nb::device::cpu>;
using SharedBool = nb::ndarray<bool, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

Eigen::Map<Matrix> matrix_of(Shared& a) {
  return {a.data(), Eigen::Index(a.shape(0)), a.ndim() > 1 ? Eigen::Index(a.shape(1)) : 1};
}
Eigen::Map<Vector> vector_of(Shared& a) { return {a.data(), Eigen::Index(a.size())}; }
Eigen::Map<BoolVector> bools_of(SharedBool& a) { return {a.data(), Eigen::Index(a.size())}; }

// Origins and z axes (count, 3) of the frames ids[0..count) in data.oMf.
void read_frames(const Data& data, const std::vector<pinocchio::FrameIndex>& ids,
                 std::size_t count, Matrix& origins, Matrix& axes) {
  origins.resize(Eigen::Index(count), 3);
  axes.resize(Eigen::Index(count), 3);
  for (std::size_t k = 0; k < count; ++k) {
    const auto& m = data.oMf[ids[k]];
    origins.row(Eigen::Index(k)) = m.translation().transpose();
    axes.row(Eigen::Index(k)) = m.rotation().col(2).transpose();
  }
}

// The placement table (B, 12) of the bodies' frames: rotation column-major, translation.
void body_table(const Data& data, const std::vector<pinocchio::FrameIndex>& ids, Matrix& out) {
  out.resize(Eigen::Index(ids.size()), 12);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const auto& m = data.oMf[ids[k]];
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) out(Eigen::Index(k), 3 * c + r) = m.rotation()(r, c);
    for (int r = 0; r < 3; ++r) out(Eigen::Index(k), 9 + r) = m.translation()[r];
  }
}

// The safety layer's arrays: fixed ones copied, the held ones shared with SafetyLayer.
struct SafetyArrays {
  std::vector<pinocchio::FrameIndex> frames;  // the bodies' frames
  Matrix bodies, solids;
  IntMatrix pairs;
  BoolMatrix support;
  Vector settings, acceleration;
  Shared pair_state, work, state;  // (P, 2), (P, 10), (n + 4 + B,)
};

}  // namespace

// The result of one step (JogStep's fields, and the safety layer's numbers).
struct StepResult {
  int status = 0;
  Vector q, qdot, x, error;
  double sigma_min = 0.0, damping = 0.0, velocity_scale = 1.0, beta = 0.0;
  BoolVector limited;
  bool any_limited = false;
  // the safety layer (when on): the task share kept, the binding pair (-1: none), the
  // closest pair and its distance [m], the group minima, acceleration limits applied
  double scale = 1.0;
  int64_t binding = -1, closest = 0;
  double nearest = 0.0;
  Vector clearance;
  bool acceleration_limited = false;
};

class JogCore {
 public:
  JogCore(const std::string& model_text, const std::vector<int64_t>& frames,
          const std::vector<int64_t>& task_frames, PlanSetup setup, Shared reference,
          Shared previous, SharedBool jogged)
      : setup_(std::move(setup)), reference_(reference), previous_(previous), jogged_(jogged) {
    model_.loadFromString(model_text);
    data_ = Data(model_);
    for (int64_t f : frames) frames_.push_back(pinocchio::FrameIndex(f));
    for (int64_t f : task_frames) task_frames_.push_back(pinocchio::FrameIndex(f));
    for (const auto f : frames_) in_range(int64_t(f), model_.nframes, "JogCore: a frame");
    placed_ = frames_;
  }

  void set_safety(const std::vector<int64_t>& frames, const Matrix& bodies, const Matrix& solids,
                  const IntMatrix& pairs, const BoolMatrix& support, const Vector& settings,
                  const Vector& acceleration, Shared pair_state, Shared work, Shared state) {
    SafetyArrays s{{}, bodies, solids, pairs, support, settings, acceleration,
                   pair_state, work, state};
    for (int64_t f : frames) s.frames.push_back(pinocchio::FrameIndex(f));
    const Eigen::Index count = Eigen::Index(frames.size()), total = pairs.rows();
    body_rows_ = IntVector::LinSpaced(count, 0, count - 1);
    A_.resize(total, model_.nv);
    bound_.resize(total);
    active_.resize(total);
    check_damper_tables(model_.nv, count, 12, body_rows_, data_.J, s.bodies, s.solids, s.pairs,
                        matrix_of(s.pair_state), s.support, s.settings, matrix_of(s.work), A_,
                        bound_, total, vector_of(s.state));
    for (const auto f : s.frames) in_range(int64_t(f), model_.nframes, "set_safety: a body frame");
    placed_ = frames_;
    placed_.insert(placed_.end(), s.frames.begin(), s.frames.end());
    safety_ = std::move(s);
  }

  // The arrays each successful step writes its result into (q_next, qdot (n,), x, error
  // (dim,), the joints at a limit (n,)): the caller copies them out.
  void set_outputs(Shared q, Shared qdot, Shared x, Shared error, SharedBool limited) {
    require(q.size() == size_t(model_.nq) && qdot.size() == size_t(model_.nv) &&
                x.size() == size_t(setup_.slots.size()) && error.size() == x.size() &&
                limited.size() == size_t(model_.nv),
            "set_outputs: q, qdot, limited (n,), x, error (dim,)");
    outputs_ = Outputs{q, qdot, x, error, limited};
  }

  // The step; with `own_last`, the last q and qdot are the output arrays' (this core's last
  // step), else last_q and last_qdot ((0,): unknown).
  StepResult step(VectorIn q, VectorIn xdot, double dt, bool tracking, VectorIn target,
                  bool held, bool own_last, VectorIn given_q, VectorIn given_qdot,
                  const PlanGains& gains, bool corrector) {
    require(outputs_.has_value() || !own_last, "step: own_last without set_outputs");
    const VectorIn last_q = own_last ? VectorIn(vector_of(outputs_->q)) : given_q;
    const VectorIn last_qdot = own_last ? VectorIn(vector_of(outputs_->qdot)) : given_qdot;
    StepResult out;
    const MatrixIn joints = setup_.joints;
    // the velocity the robot has, when q continues the last step ((0,): unknown)
    const bool known = last_qdot.size() && continues(q, last_q, joints.row(JUMP).transpose(), dt);
    const Vector previous_qdot = known ? Vector(last_qdot) : Vector();
    auto reference = vector_of(reference_), previous = vector_of(previous_);
    auto jogged = bools_of(jogged_);
    const BoolVector was_jogged = jogged;  // before this step's plan
    pinocchio::computeJointJacobians(model_, data_, q);
    for (const auto f : placed_) pinocchio::updateFramePlacement(model_, data_, f);
    read_frames(data_, frames_, frames_.size(), origins_, axes_);
    const Plan plan = robin::plan(setup_, q, xdot, dt, tracking, target,
                                  Held{reference, previous, jogged, held, last_q}, gains,
                                  origins_, axes_, data_.J, jacobians_);
    if (plan.status) {  // nothing changed: the general path raises the error
      out.status = plan.status;
      return out;
    }
    const LimitedSolution& solved = plan.solved;
    Vector qdot = solved.qdot, q_next = solved.q_next;
    // the step as taken: the plan's, or the safe one the layer made of it
    const Plan* taken = &plan;
    Plan safe_plan;
    if (safety_) {
      SafetyArrays& s = *safety_;
      auto pair_state = matrix_of(s.pair_state);
      auto work = matrix_of(s.work);
      auto state = vector_of(s.state);
      saved_pair_state_ = pair_state;  // what the layer carries to the next step (work
      saved_state_ = state;            // holds this step's distances only)
      body_table(data_, s.frames, table_);
      const Eigen::Index n = q.size();
      const auto [count, closest, violated] =
          dampers(q, qdot, previous_qdot, dt, table_, body_rows_, data_.J, s.bodies,
                        s.solids, s.pairs, pair_state, s.support, s.settings, work, A_,
                        bound_, active_, state);
      out.closest = closest;
      out.nearest = work(closest, 0);
      out.clearance = state.segment(n, 4);
      if (violated) {
        const Matrix A = A_.topRows(count);
        const Vector bound = bound_.head(count);
        const Limits limits{joints.row(LOWER).transpose(), joints.row(UPPER).transpose(),
                            joints.row(VMAX).transpose()};
        auto [safe, scale, binding] =
            resolve(qdot, plan.jac, solved.free, A, bound, q, limits, dt);
        out.scale = scale;
        if (scale < 1.0) out.binding = active_[binding];
        const Vector step = safe * dt;
        safe_plan = plan;
        LimitedSolution& taken_solution = safe_plan.solved;
        taken_solution.qdot = safe;
        taken_solution.q_next = (q + step).cwiseMax(limits.lower).cwiseMin(limits.upper);
        taken_solution.promised = plan.jac * step;
        taken_solution.reach = step.array().abs().maxCoeff();
        taken_solution.movable = (step.array() != 0.0).any() && solved.movable;
        qdot = std::move(safe);
        q_next = taken_solution.q_next;
        taken = &safe_plan;
      }
    }
    if (corrector && taken->solved.movable) {
      for (int k = 0; k < CORRECTOR_ITERATIONS; ++k) {
        pinocchio::forwardKinematics(model_, data_, q_next);
        for (std::size_t i = 0; i < task_frames_.size(); ++i)
          pinocchio::updateFramePlacement(model_, data_, task_frames_[i]);
        read_frames(data_, frames_, task_frames_.size(), origins_, axes_);
        auto [status, corrected, again] =
            correct(setup_, plan.state, q_next, q, *taken, dt, origins_, axes_);
        if (status) {  // the general path raises it
          restore();
          out.status = status;
          return out;
        }
        q_next = std::move(corrected);
        if (!again) break;
      }
      qdot = (q_next - q) / dt;
    }
    BoolVector new_jogged = plan.jogged;
    if (safety_ && limit_acceleration(qdot, previous_qdot, dt, plan.jac, taken->solved.free,
                                      joints.row(VLIMIT).transpose(), safety_->acceleration)) {
      q_next = (q + qdot * dt)
                   .cwiseMax(joints.row(LOWER).transpose())
                   .cwiseMin(joints.row(UPPER).transpose());
      qdot = (q_next - q) / dt;
      out.acceleration_limited = true;
      // a coordinate released while the joints still brake is held where it comes to rest
      new_jogged = new_jogged.array() || was_jogged.array();
    }
    if (!std::isfinite(qdot.dot(qdot) + q_next.dot(q_next))) {
      restore();
      out.status = NON_FINITE;
      out.q = q_next;
      out.qdot = qdot;
      return out;
    }
    reference = plan.reference;  // commit the held state
    previous = plan.state;
    jogged = new_jogged;
    out.q = std::move(q_next);
    out.qdot = std::move(qdot);
    out.x = plan.state;
    out.error = plan.error;
    out.sigma_min = solved.sigma_min;
    out.damping = solved.damping;
    out.velocity_scale = solved.scale * plan.shrink;
    out.beta = solved.beta;
    out.limited = solved.limited;
    out.any_limited = solved.any_limited;
    return out;
  }

 private:
  // the safety layer's held arrays as they were before this step (not the work array: the
  // distances of one step, rewritten by the next)
  void restore() {
    if (!safety_) return;
    matrix_of(safety_->pair_state) = saved_pair_state_;
    vector_of(safety_->state) = saved_state_;
  }

  Model model_;
  Data data_;
  // the frames the step reads, and those with the bodies' frames (placed each step)
  std::vector<pinocchio::FrameIndex> frames_, task_frames_, placed_;
  PlanSetup setup_;
  Shared reference_, previous_;
  SharedBool jogged_;
  std::optional<SafetyArrays> safety_;
  // scratch of one step
  Matrix origins_, axes_, table_, A_, jacobians_;
  Vector bound_;
  IntVector active_, body_rows_;
  Matrix saved_pair_state_;
  Vector saved_state_;
  struct Outputs {
    Shared q, qdot, x, error;
    SharedBool limited;
  };
  std::optional<Outputs> outputs_;

 public:
  // a successful step's result into the output arrays
  void write(const StepResult& r) {
    vector_of(outputs_->q) = r.q;
    vector_of(outputs_->qdot) = r.qdot;
    vector_of(outputs_->x) = r.x;
    vector_of(outputs_->error) = r.error;
    bools_of(outputs_->limited) = r.limited;
  }
};

}  // namespace robin

void bind_step(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.attr("LIMIT_TOLERANCE") = LIMIT_TOLERANCE;
  m.attr("COMMAND_LIMIT") = COMMAND_LIMIT;
  m.attr("CORRECTOR_ITERATIONS") = CORRECTOR_ITERATIONS;
  nb::class_<PlanSetup>(m, "PlanSetup", "What a developed-view plan keeps from step to step.")
      .def(
          "__init__",
          [](PlanSetup* self, const IntVector& slots, const IntVector& kinds, const Vector& radii,
             Eigen::Index first_point, const BoolMatrix& support, double radius, double h_star,
             const Vector& k2, const Matrix& obstacles, const Matrix& weight, bool report_form,
             double link_scale, const Matrix& joints, const BoolVector& locked) {
            new (self) PlanSetup{slots,  kinds,  radii,     first_point, support,
                                 radius, h_star, k2,        obstacles,   weight,
                                 report_form, link_scale, joints, locked};
          },
          arg("slots"), arg("kinds"), arg("radii"), arg("first_point"), arg("support"),
          arg("radius"), arg("h_star"), arg("k2"), arg("obstacles"), arg("weight"),
          arg("report_form"), arg("link_scale"), arg("joints"), arg("locked"));
  nb::class_<PlanGains>(m, "PlanGains", "The gains of one step.")
      .def(nb::init<double, double, double, double, double>(), arg("feedback"),
           arg("null_space"), arg("centring"), arg("threshold"), arg("max_damping"));
  nb::class_<JogCore>(m, "JogCore",
                      "The whole JOG step of a developed-view stack (JogController's fast path).")
      .def(nb::init<const std::string&, const std::vector<int64_t>&, const std::vector<int64_t>&,
                    PlanSetup, Shared, Shared, SharedBool>(),
           arg("model"), arg("frames"), arg("task_frames"), arg("setup"), arg("reference"),
           arg("previous"), arg("jogged"))
      .def("set_safety", &JogCore::set_safety, arg("frames"), arg("bodies"), arg("solids"),
           arg("pairs"), arg("support"), arg("settings"), arg("acceleration"),
           arg("pair_state"), arg("work"), arg("state"))
      .def("set_outputs", &JogCore::set_outputs, arg("q"), arg("qdot"), arg("x"), arg("error"),
           arg("limited"))
      .def(
          "step",
          // positional only (nanobind's quicker call): q, xdot, dt, target (None: jog),
          // held, own_last, last_q, last_qdot (None: unknown), gains, corrector
          [](JogCore& core, VectorIn q, VectorIn xdot, double dt,
             const std::optional<VectorIn>& target, bool held, bool own_last,
             const std::optional<VectorIn>& last_q, const std::optional<VectorIn>& last_qdot,
             const PlanGains& gains, bool corrector) {
            const Vector empty;
            const VectorIn none(empty);
            const StepResult r =
                core.step(q, xdot, dt, target.has_value(), target ? *target : none, held,
                          own_last, last_q ? *last_q : none, last_qdot ? *last_qdot : none,
                          gains, corrector);
            if (r.status == 0) core.write(r);
            const Vector& c = r.clearance.size() ? r.clearance : Vector::Zero(4).eval();
            return nb::make_tuple(r.status, r.sigma_min, r.damping, r.velocity_scale, r.beta,
                                  r.any_limited, r.scale, r.binding, r.closest, r.nearest, c[0],
                                  c[1], c[2], c[3], r.acceleration_limited);
          },
          "One step (q, xdot, dt, target or None, held, own_last, last_q or None, last_qdot "
          "or None, gains, corrector): on success (status 0) writes q_next, qdot, x, error "
          "and the limited joints into the output arrays (set_outputs) and returns (status, "
          "sigma_min, damping, velocity_scale, null_space_scale, any_limited, the safety "
          "layer's task share, binding pair, closest pair, its distance, the four group "
          "minima, acceleration limited); a failed step (status > 0) writes nothing.");
}
