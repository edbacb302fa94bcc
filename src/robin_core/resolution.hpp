// How the 3D safety layer makes a planned joint velocity safe (robin_pin/safety/resolution.py):
// the least change in the null space that meets every damper, the largest share of the task
// motion the null space can make safe, the task motion alone scaled, a halt; and the joint
// acceleration limits of a step (SafetyLayer.limit_acceleration).
#pragma once
#include <tuple>

#include "common.hpp"

namespace robin {

constexpr double BISECTION_TOLERANCE = 1.0 / 64.0;  // safety.BISECTION_TOLERANCE

// The joint limits a safe velocity keeps: position (n,) [rad] and velocity (n,) [rad/s].
struct Limits {
  VectorIn lower, upper, vmax;
};

// The safe qdot, the task share s kept and the binding damper row (-1: none) for a planned
// qdot that violates a damper A qdot >= bound (A (k, n), bound (k,)); jac (m, n) the task
// Jacobian over the free joints.
std::tuple<Vector, double, Eigen::Index> resolve(const Vector& qdot, const Matrix& jac,
                                                 const BoolVector& free, const Matrix& A,
                                                 const Vector& bound, VectorIn q,
                                                 const Limits& limits, double dt);

// qdot (n,) within the joint acceleration limits (n,) [rad/s^2] of previous over dt, the
// task keeping priority; whether it was shortened. previous (0,): unknown, no limit.
bool limit_acceleration(Vector& qdot, VectorIn previous, double dt, const Matrix& jac,
                        const BoolVector& free, VectorIn vmax, VectorIn acceleration);

}  // namespace robin
