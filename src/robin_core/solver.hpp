// The numerical core of a JOG step (robin_pin/solver.py): damped least squares with the
// null-space term within the joint limits (report eq. 11), and the Newton correction.
// Shapes: jac (m, n), m the task dimension, n the joints; joint vectors (n,).
#pragma once
#include <tuple>

#include "common.hpp"

namespace robin {

// Eigenvalues (m,) ascending and orthonormal eigenvectors (columns, (m, m)) of a small
// symmetric matrix by cyclic Jacobi rotations.
std::tuple<Vector, Matrix> symmetric_eigen(MatrixIn matrix);

// J M J^T + lambda^2 I (m, m) over the joints `columns` (indices), M = diag(metric).
Matrix gram(MatrixIn jac, IntIn columns, VectorIn metric, double damping);

// (J M J^T + lambda^2 I)^-1 (m, m) over the joints `columns`, M = diag(metric) (n,), its
// sigma_min and lambda = max_damping sqrt(1 - (sigma_min / threshold)^2) below the
// threshold (else 0); an exactly singular direction with no damping is dropped.
// Returns (inverse, sigma_min, damping).
// `columns` as joint indices (as numba's kernel: np.flatnonzero(free), np.arange(n)) ...
std::tuple<Matrix, double, double> damped_inverse(MatrixIn jac, IntIn columns, VectorIn metric,
                                                  double threshold, double max_damping);
// ... or as a mask (n,) of the joints taken (the same joints in ascending order).
std::tuple<Matrix, double, double> damped_inverse(MatrixIn jac, BoolIn columns, VectorIn metric,
                                                  double threshold, double max_damping);

// (J J^T + lambda^2 I)^-1 (m, m) over `columns` by Cholesky; (0, 0) when not positive
// definite (singular J and lambda = 0).
Matrix unweighted(MatrixIn jac, IntIn columns, double damping);

// matrix (m, m) @ vector (m,) in a loop.
Vector times(MatrixIn matrix, VectorIn vector);

// What damped_solve returns: qdot (n,), (J M J^T + lambda^2 I)^-1 (m, m), sigma_min,
// lambda, the task scale s and the null-space share beta.
struct DampedSolution {
  Vector qdot;
  Matrix inverse;
  double sigma_min;
  double damping;
  double scale;
  double beta;
};

// qdot = s J^+ v + beta (I - J^# J) g over the `free` joints, the others keeping
// `fixed_qdot` (eq. 11; J^+ weighted by M = diag(metric), J^# unweighted). gradient (n,)
// or (0,) for none.
DampedSolution damped_solve(MatrixIn jac, BoolIn free, VectorIn fixed_qdot, VectorIn command,
                            VectorIn gradient, VectorIn vmax, double threshold,
                            double max_damping, VectorIn metric);

// What solve returns (the Python tuple in this order).
struct LimitedSolution {
  Vector qdot;        // (n,) [rad/s]
  Vector q_next;      // (n,) clipped to the limits
  BoolVector limited; // (n,) joints stopped at a limit
  BoolVector free;    // (n,) free joints of the last solve
  Matrix inverse;     // (m, m) (J M J^T + lambda^2 I)^-1 of the last solve
  double sigma_min;
  double damping;
  double scale;
  double beta;
  Vector promised;    // (m,) J qdot dt
  double reach;       // max |qdot| dt [rad]
  bool movable;       // some joint free
  bool any_limited;   // some joint limited
};

// damped_solve within the position limits [lower, upper] (n,) [rad] over dt [s]: a joint
// that would cross one is stopped at it and the others re-solved; `locked` never move.
LimitedSolution solve(VectorIn q, MatrixIn jac, VectorIn command, VectorIn gradient,
                      BoolIn locked, VectorIn lower, VectorIn upper, VectorIn vmax, double dt,
                      double threshold, double max_damping, VectorIn metric);

// One Newton correction of q_next (n,): + M J_f^T inverse residual on the free joints,
// not applied if it crosses a limit or exceeds vlimit [rad/s] over dt. Returns the
// configuration and whether another correction is worth making.
std::tuple<Vector, bool> correction(VectorIn q, VectorIn q_next, MatrixIn jac, BoolIn free,
                                    MatrixIn inverse, VectorIn residual, VectorIn lower,
                                    VectorIn upper, VectorIn vlimit, double dt, double reach,
                                    VectorIn metric);

}  // namespace robin
