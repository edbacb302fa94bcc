// The compiled part of the JOG's 3D safety layer (robin_pin/safety.py): the pairs' signed
// distances, their rate rows n . v(witness), the velocity dampers of one step, the
// null-space projector, Hildreth's least change and the acceleration excess.
// Lengths [m], joint vectors (n,) [rad, rad/s], frame 0 throughout.
#pragma once
#include <cstdint>
#include <tuple>

#include "common.hpp"
#include "distances.hpp"

namespace robin {
// pair kinds (column 0 of the pair table): a body against a solid, or two bodies
constexpr int64_t SOLID_PAIR = 0, BODY_PAIR = 1;
// tolerance [m/s] on a damper inequality (robin_pin.safety.RATE_TOLERANCE)
constexpr double RATE_TOLERANCE = 1e-9;

using IntMatrix = Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using IntMatrixIn = Eigen::Ref<const IntMatrix>;
using IntOut = Eigen::Ref<IntVector>;

// _excess: max |qdot - previous| / (acceleration dt), 0 for an unknown previous ((0,)).
double excess(VectorIn qdot, VectorIn previous, VectorIn acceleration, double dt);

// _null_projector: N = F - J_f^T (J_f J_f^T)^+ J_f (n, n) of the task Jacobian jac (m, n)
// over the `free` joints (n,) (F = diag(free), J_f = J F); singular task directions dropped.
Matrix null_projector(MatrixIn jac, BoolIn free);

// _least_change: the least-norm y (n,) with G y >= need (k,), G (k, n), by Hildreth's dual
// coordinate ascent on the multipliers lam (k,) >= 0 (updated in place: a warm start);
// stops when no row is violated by more than 1e-9, when a sweep changes y by less than
// 1e-12, or after 200 sweeps.
Vector least_change(MatrixIn G, VectorIn need, VectorOut lam);

// _pair_distances: writes into work (P, 10) the distance, the witnesses on the first and
// second body (6) and the normal (3) of every pair of `pairs` (P, >= 3: kind, first,
// second). bodies (B, 7 + n): a, b, radius in their frame (then levers), placed by the rows
// `rows` (B,) of the placement table (K, 12) [rotation column-major, translation];
// pair_state (P, 2): allowance, slack (updated); moved (B,): each body's motion bound [m]
// since the last call. A pair farther than `far` beyond its allowance keeps a lower bound.
// _pair_distances' checks of its tables (placement table (table_rows, table_cols)): the
// shapes, and every index in range (once, before the calls that trust them).
void check_pairs(Eigen::Index table_rows, Eigen::Index table_cols, IntIn rows, MatrixIn bodies,
                 MatrixIn solids, IntMatrixIn pairs, MatrixIn pair_state, MatrixIn work);

// Without checks: check_pairs has passed on these tables.
void pair_distances(MatrixIn table, IntIn rows, MatrixIn bodies, MatrixIn solids,
                    IntMatrixIn pairs, MatrixOut pair_state, double far, MatrixOut work,
                    const double* moved);

// _rate_row: d(distance)/dq of one pair (kind, first, second, ...) into row[0..count):
// n . v of the witness on the first body (witness[0..3)), minus that of the second
// (witness[3..6)) for a body pair; support (B, >= count) the joints moving each body.
void rate_row(const StridedMatrixIn& joint_jacobians, const int64_t* pair,
              const BoolMatrixIn& support, const double* witness, const double* normal,
              double* row, int64_t count);

// _rate_rows: rate_row of every pair into out (P, n); witness (P, 6), normals (P, 3).
void rate_rows(const StridedMatrixIn& joint_jacobians, IntMatrixIn pairs,
               const BoolMatrixIn& support, MatrixIn witness, MatrixIn normals, MatrixOut out);

// _check's checks of its tables (check_pairs' too) for n joints; `active` is the size of
// the active buffer.
void check_damper_tables(Eigen::Index n, Eigen::Index table_rows, Eigen::Index table_cols,
                         IntIn rows, const StridedMatrixIn& joint_jacobians, MatrixIn bodies,
                         MatrixIn solids, IntMatrixIn pairs, MatrixIn pair_state,
                         const BoolMatrixIn& support, VectorIn settings, MatrixIn work,
                         MatrixIn A, VectorIn bound, Eigen::Index active, VectorIn state);

// _check: the velocity dampers of one step (module doc of safety.py, steps 1-3) written
// into work (distances), A (k, n), bound (k,) and active (k,) (their pairs), state (the last
// q (n,), the group minima (4,), the bodies' motion (B,)); settings: influence, approach
// speed, far, the acceleration limits (n,). Returns (k, the pair nearest beyond its
// allowance, whether qdot violates a damper). Without checks: check_damper_tables has
// passed on these tables.
std::tuple<int64_t, int64_t, bool> dampers(
    VectorIn q, VectorIn qdot, VectorIn previous_qdot, double dt, MatrixIn table, IntIn rows,
    const StridedMatrixIn& joint_jacobians, MatrixIn bodies, MatrixIn solids, IntMatrixIn pairs,
    MatrixOut pair_state, const BoolMatrixIn& support, VectorIn settings, MatrixOut work,
    MatrixOut A, VectorOut bound, IntOut active, VectorOut state);
}  // namespace robin
