// The JOG plan of a stack of developed-view tasks (robin_pin/jog.py, report eq. 11, 19-30):
// input checks, developed view and its Jacobian, error with the held coordinates, objective
// gradient, damped weighted solve within the limits; and one Newton correction.
#pragma once
#include "common.hpp"
#include "solver.hpp"

namespace robin {

// Status codes beyond those of the developed view (ON_AXIS 1, RADIAL_AXIS 2)
constexpr int OVERFLOW_STATUS = 3, POINT_ON_AXIS = 4, BAD_INPUT = 5, CLIPPED = 6;
// Rows of JogController._joints
constexpr Eigen::Index LOWER = 0, UPPER = 1, VMAX = 2, VLIMIT = 3, MIDDLE = 4, HALF_RANGE2 = 5,
                       JUMP = 6, METRIC = 7;
constexpr double LIMIT_TOLERANCE = 1e-9;  // [rad] on a q given outside its limits
constexpr double COMMAND_LIMIT = 1e6;     // largest task command given to the solver

// What stays the same from step to step: the task stack (coordinate k is kind kinds[k] of
// frame slots[k] on a pipe of radius radii[k]), the points (frames first_point... of the
// frames read), their supports (F, n), the objective's arguments (Objective.kernel_arguments)
// and the joints (JogController._joints (8, n), locked (n,)).
struct PlanSetup {
  IntVector slots, kinds;
  Vector radii;
  Eigen::Index first_point;
  BoolMatrix support;
  double radius, h_star;
  Vector k2;
  Matrix obstacles, weight;
  bool report_form;
  double link_scale;
  Matrix joints;
  BoolVector locked;
};

// The settings of one step (the controller's gains at the time).
struct PlanGains {
  double feedback, null_space, centring, threshold, max_damping;
};

// The held state the plan starts from: the reference and previous state (dim,) (valid when
// held), the coordinates jogged in the last step, and the last configuration ((0,): none).
struct Held {
  VectorIn reference, previous;
  BoolIn jogged;
  bool held;
  VectorIn last_q;
};

// What the plan found: its status (0 or a failure: then only state and error may be set),
// the new held values (reference, state, jogged), the error, the stacked Jacobian, the
// solve and the shrink factor of a too large command.
struct Plan {
  int status = 0;
  Vector state, error, reference;
  BoolVector jogged;
  Matrix jac;
  LimitedSolution solved;
  double shrink = 1.0;
};

// q is within jump dt (n,) of last in every joint.
bool continues(VectorIn q, VectorIn last, VectorIn jump, double dt);

// The plan at q, from the frames' origins and z axes (F, 3) and data.J (6, n) at q;
// `jacobians` is the buffer of the frames' Jacobians (lwa_jacobians), kept by the caller.
Plan plan(const PlanSetup& setup, VectorIn q, VectorIn xdot, double dt, bool tracking,
          VectorIn target, const Held& held, const PlanGains& gains, MatrixIn origins,
          MatrixIn axes, StridedMatrixIn joint_jacobians, Matrix& jacobians);

// One correction of q_next: the residual is the promised task motion minus the motion from
// states to the coordinates at q_next (the task frames' origins and axes there). Returns the
// developed-view status, the configuration and whether to correct again.
std::tuple<int, Vector, bool> correct(const PlanSetup& setup, VectorIn states, VectorIn q_next,
                                      VectorIn q, const Plan& plan, double dt, MatrixIn origins,
                                      MatrixIn axes);

}  // namespace robin
