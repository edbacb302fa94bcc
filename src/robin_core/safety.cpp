// The compiled part of the 3D safety layer (see safety.hpp and robin_pin/safety.py: the same
// loops and arithmetic as its numba kernels). Where numba called BLAS (the @ products of
// _null_projector and _least_change) the sums follow OpenBLAS's order and fused
// multiply-adds (bit-identical to numba with scipy's OpenBLAS for rows of < 16 joints).
#include "safety.hpp"

#include <Python.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver.hpp"

namespace robin {
namespace {
using Eigen::Index;
const double INF = std::numeric_limits<double>::infinity();

// numba raises ZeroDivisionError on a float division by zero
[[noreturn]] void zero_division() {
  PyErr_SetString(PyExc_ZeroDivisionError, "division by zero");
  throw nb::python_error();
}
// x . y over `count` entries, as BLAS ddot: in order, fused multiply-adds
double fused_dot(const double* x, const double* y, Index count) {
  double total = 0.0;
  for (Index i = 0; i < count; ++i) total = std::fma(x[i], y[i], total);
  return total;
}
// a0 x0 + a1 x1 (+ a2 x2 + a3 x3) with OpenBLAS's fused multiply-adds
double fused_pair(double a0, double x0, double a1, double x1) { return std::fma(a0, x0, a1 * x1); }
double fused_four(const double* a, Index stride, const double* x) {
  return std::fma(a[3 * stride], x[3],
                  std::fma(a[2 * stride], x[2], fused_pair(a[0], x[0], a[stride], x[1])));
}
// G^T lam (n,) for G (k, n), summed as OpenBLAS's dgemv_n (numba's G.T @ lam) does: rows
// of the result in blocks of four take the entries of lam four, two and one at a time, the
// last n mod 4 rows sum in order (n < 4: in pairs or fours first)
Vector transposed_times(MatrixIn G, VectorIn lam) {
  const Index k = G.rows(), n = G.cols(), body = n & ~Index(3);
  const Index stride = G.outerStride();
  Vector y(n);
  for (Index c = 0; c < n; ++c) {
    const double* a = G.data() + c;  // a[i * stride] = G(i, c)
    double total = 0.0;
    Index i = 0;
    if (c < body) {
      for (; i + 4 <= k; i += 4) total = total + fused_four(a + i * stride, stride, lam.data() + i);
      if ((k - i) & 2) {
        total = total + fused_pair(a[i * stride], lam[i], a[(i + 1) * stride], lam[i + 1]);
        i += 2;
      }
      if ((k - i) & 1) total = total + a[i * stride] * lam[i];
      y[c] = total;
      continue;
    }
    for (; body == 0 && i + 4 <= k; i += 4) {
      const double* block = a + i * stride;
      if (n == 1) {
        total = total + fused_four(block, stride, lam.data() + i);
      } else {
        total = total + fused_pair(block[0], lam[i], block[stride], lam[i + 1]);
        total = total + fused_pair(block[2 * stride], lam[i + 2], block[3 * stride], lam[i + 3]);
      }
    }
    for (; i < k; ++i) total = std::fma(a[i * stride], lam[i], total);
    y[c] = 0.0 + total;
  }
  return y;
}
}  // namespace

double excess(VectorIn qdot, VectorIn previous, VectorIn acceleration, double dt) {
  if (previous.size() == 0) return 0.0;
  require(previous.size() >= qdot.size() && acceleration.size() >= qdot.size(),
          "_excess: previous and acceleration need qdot's size");
  double worst = 0.0;
  for (Index i = 0; i < qdot.size(); ++i) {
    const double limit = acceleration[i] * dt;
    if (limit == 0.0) zero_division();
    worst = py_max(worst, std::fabs(qdot[i] - previous[i]) / limit);
  }
  return worst;
}

Matrix null_projector(MatrixIn jac, BoolIn free) {
  const Index m = jac.rows(), n = jac.cols();
  require(free.size() == n, "_null_projector: free (n,) for jac (m, n)");
  const Matrix inverse = std::get<0>(damped_inverse(jac, free, Vector::Ones(n), 0.0, 0.0));
  Matrix out = Matrix::Zero(n, n);
  // inverse @ J_f (m, n) as BLAS dgemm (in order, fused), on the free columns only (the
  // others are not read)
  Matrix weights(m, n);
  for (Index c = 0; c < n; ++c) {
    if (!free[c]) continue;
    out(c, c) = 1.0;
    for (Index r = 0; r < m; ++r) {
      double total = 0.0;
      for (Index k = 0; k < m; ++k) total = std::fma(inverse(r, k), jac(k, c), total);
      weights(r, c) = total;
    }
  }
  for (Index a = 0; a < n; ++a) {
    if (!free[a]) continue;
    for (Index b = 0; b < n; ++b) {
      if (!free[b]) continue;
      double total = 0.0;
      for (Index r = 0; r < m; ++r) total += jac(r, a) * weights(r, b);
      out(a, b) -= total;
    }
  }
  return out;
}

Vector least_change(MatrixIn G, VectorIn need, VectorOut lam) {
  const Index k = G.rows(), n = G.cols();
  require(need.size() >= k && lam.size() >= k, "_least_change: need and lam (k,) for G (k, n)");
  std::vector<double> norms(k);
  for (Index i = 0; i < k; ++i) {
    norms[i] = fused_dot(G.row(i).data(), G.row(i).data(), n);
    lam[i] = py_max(lam[i], 0.0);
  }
  Vector y = transposed_times(G, lam.head(k));
  for (int sweep = 0; sweep < 200; ++sweep) {
    double worst = 0.0, moved = 0.0;
    for (Index i = 0; i < k; ++i) {
      if (norms[i] < 1e-18) continue;
      const double gap = need[i] - fused_dot(G.row(i).data(), y.data(), n);
      const double step = py_max(-lam[i], gap / norms[i]);
      if (step != 0.0) {
        lam[i] += step;
        for (Index c = 0; c < n; ++c) y[c] += step * G(i, c);
        moved = py_max(moved, std::fabs(step) * std::sqrt(norms[i]));
      }
      worst = py_max(worst, gap);
    }
    if (worst < 1e-9 || moved < 1e-12) break;
  }
  return y;
}

void check_pairs(Index table_rows, Index table_cols, IntIn rows, MatrixIn bodies,
                 MatrixIn solids, IntMatrixIn pairs, MatrixIn pair_state, MatrixIn work) {
  const Index count = bodies.rows(), total = pairs.rows();
  require(bodies.cols() >= 7 && rows.size() >= count && table_cols >= 12,
          "_pair_distances: bodies (B, >= 7), rows (B,), table (K, 12)");
  require(pairs.cols() >= 3 && pair_state.rows() >= total && pair_state.cols() >= 2 &&
              work.rows() >= total && work.cols() >= 10,
          "_pair_distances: pairs (P, >= 3), pair_state (P, 2), work (P, 10)");
  for (Index k = 0; k < count; ++k)
    in_range(rows[k], table_rows, "_pair_distances: a body's placement row is out of range");
  for (Index p = 0; p < total; ++p) {
    in_range(pairs(p, 1), count, "_pair_distances: a pair's first body is out of range");
    if (pairs(p, 0) == BODY_PAIR) {
      in_range(pairs(p, 2), count, "_pair_distances: a pair's second body is out of range");
    } else {
      in_range(pairs(p, 2), solids.rows(), "_pair_distances: a pair's solid is out of range");
      const int64_t kind = static_cast<int64_t>(solids(pairs(p, 2), 0));
      require(solids.cols() >= 2 && solids.cols() >= row_width(kind),
              "_pair_distances: a solid row is too short for its kind");
    }
  }
}

void pair_distances(MatrixIn table, IntIn rows, MatrixIn bodies, MatrixIn solids,
                    IntMatrixIn pairs, MatrixOut pair_state, double far, MatrixOut work,
                    const double* moved) {
  const Index count = bodies.rows(), total = pairs.rows();
  // the bodies' ends in frame 0 and the radii of their bounding spheres
  Matrix a(count, 3), b(count, 3);
  std::vector<double> reach(count);
  for (Index k = 0; k < count; ++k) {
    const double* placement = table.row(rows[k]).data();
    double half = 0.0;
    for (int i = 0; i < 3; ++i) {
      a(k, i) = b(k, i) = placement[9 + i];
      for (int j = 0; j < 3; ++j) {
        a(k, i) += placement[3 * j + i] * bodies(k, j);
        b(k, i) += placement[3 * j + i] * bodies(k, 3 + j);
      }
      const double side = b(k, i) - a(k, i);
      half += side * side;
    }
    reach[k] = 0.5 * std::sqrt(half) + bodies(k, 6);
  }
  for (Index p = 0; p < total; ++p) {
    const int64_t kind = pairs(p, 0), i = pairs(p, 1), j = pairs(p, 2);
    const double allowance = pair_state(p, 0);
    double& slack = pair_state(p, 1);
    double& distance = work(p, 0);
    double* witness = &work(p, 1);
    double* normal = &work(p, 7);
    const double left = slack - moved[i] - (kind == BODY_PAIR ? moved[j] : 0.0);
    if (left > 0.0) {  // too far to matter yet: a lower bound, not evaluated
      slack = left;
      distance = allowance + far + left;
      continue;
    }
    slack = -INF;
    if (kind == SOLID_PAIR && solids(j, 0) == PIPE) {  // the main pipe in closed form
      const double ax = a(i, 0), ay = a(i, 1), bx = b(i, 0), by = b(i, 1);
      const double vx = bx - ax, vy = by - ay;
      const double v2 = vx * vx + vy * vy;
      const double t = v2 > 0.0 ? py_min(py_max(-(ax * vx + ay * vy) / v2, 0.0), 1.0) : 0.0;
      const double x = ax + t * vx, y = ay + t * vy;
      const double rho = std::sqrt(x * x + y * y);
      witness[0] = x, witness[1] = y, witness[2] = a(i, 2) + t * (b(i, 2) - a(i, 2));
      if (rho > 0.0) {
        normal[0] = x / rho, normal[1] = y / rho;
      } else {
        normal[0] = 1.0, normal[1] = 0.0;
      }
      normal[2] = 0.0;
      distance = rho - solids(j, 1) - bodies(i, 6);
      slack = distance - allowance - far;
    } else if (kind == SOLID_PAIR) {
      const double* row = solids.row(j).data();
      const double x = 0.5 * (a(i, 0) + b(i, 0));
      const double y = 0.5 * (a(i, 1) + b(i, 1));
      const double z = 0.5 * (a(i, 2) + b(i, 2));
      const double bound = solid_value(row, x, y, z) - reach[i];
      if (bound > allowance + far) {
        distance = bound;
        slack = bound - allowance - far;
        continue;
      }
      distance = capsule_solid(row, &a(i, 0), &b(i, 0), bodies(i, 6), witness, normal);
    } else {
      double gap = 0.0;  // of the bounding spheres
      for (int c = 0; c < 3; ++c) {
        const double offset = a(i, c) + b(i, c) - a(j, c) - b(j, c);
        gap += offset * offset;
      }
      gap = 0.5 * std::sqrt(gap) - reach[i] - reach[j];
      if (gap > allowance + far) {
        distance = gap;
        slack = gap - allowance - far;
        continue;
      }
      distance = capsule_capsule(&a(i, 0), &b(i, 0), bodies(i, 6), &a(j, 0), &b(j, 0),
                                 bodies(j, 6), witness, witness + 3, normal);
    }
  }
}

void rate_row(const StridedMatrixIn& joint_jacobians, const int64_t* pair,
              const BoolMatrixIn& support, const double* witness, const double* normal,
              double* row, int64_t count) {
  for (int64_t col = 0; col < count; ++col) row[col] = 0.0;
  point_rate_row(joint_jacobians, support.row(pair[1]).data(), witness, normal, row, count, 1.0);
  if (pair[0] == BODY_PAIR)
    point_rate_row(joint_jacobians, support.row(pair[2]).data(), witness + 3, normal, row, count,
                   -1.0);
}

namespace {
// rate_row's reads stay within joint_jacobians (6, >= n), support (B, >= n) and the bodies
void check_rates(const StridedMatrixIn& joint_jacobians, IntMatrixIn pairs,
                 const BoolMatrixIn& support, Index n) {
  require(joint_jacobians.rows() >= 6 && joint_jacobians.cols() >= n && support.cols() >= n &&
              pairs.cols() >= 3,
          "rate rows: joint_jacobians (6, n), support (B, n), pairs (P, >= 3)");
  for (Index p = 0; p < pairs.rows(); ++p) {
    in_range(pairs(p, 1), support.rows(), "rate rows: a pair's first body is out of range");
    if (pairs(p, 0) == BODY_PAIR)
      in_range(pairs(p, 2), support.rows(), "rate rows: a pair's second body is out of range");
  }
}
}  // namespace

void rate_rows(const StridedMatrixIn& joint_jacobians, IntMatrixIn pairs,
               const BoolMatrixIn& support, MatrixIn witness, MatrixIn normals, MatrixOut out) {
  const Index total = pairs.rows(), n = out.cols();
  check_rates(joint_jacobians, pairs, support, n);
  require(witness.rows() >= total && witness.cols() >= 6 && normals.rows() >= total &&
              normals.cols() >= 3 && out.rows() >= total,
          "_rate_rows: witness (P, 6), normals (P, 3), out (P, n)");
  for (Index p = 0; p < total; ++p)
    rate_row(joint_jacobians, pairs.row(p).data(), support, witness.row(p).data(),
             normals.row(p).data(), &out(p, 0), n);
}

void check_damper_tables(Index n, Index table_rows, Index table_cols, IntIn rows,
                         const StridedMatrixIn& joint_jacobians, MatrixIn bodies,
                         MatrixIn solids, IntMatrixIn pairs, MatrixIn pair_state,
                         const BoolMatrixIn& support, VectorIn settings, MatrixIn work,
                         MatrixIn A, VectorIn bound, Index active, VectorIn state) {
  const Index total = pairs.rows(), count_bodies = bodies.rows();
  require(settings.size() >= 3 + n && bodies.cols() >= 7 + n,
          "_check: settings (3 + n,), bodies (B, 7 + n)");
  require(state.size() == n + 4 + count_bodies, "_check: state (n + 4 + B,)");
  require(pairs.cols() >= 4 && A.rows() >= total && A.cols() >= n && bound.size() >= total &&
              active >= total,
          "_check: pairs (P, 4), A (P, n), bound (P,), active (P,)");
  for (Index p = 0; p < total; ++p)
    in_range(pairs(p, 3), 4, "_check: a pair's group is out of range");
  check_rates(joint_jacobians, pairs, support, A.cols());
  check_pairs(table_rows, table_cols, rows, bodies, solids, pairs, pair_state, work);
}

std::tuple<int64_t, int64_t, bool> dampers(
    VectorIn q, VectorIn qdot, VectorIn previous_qdot, double dt, MatrixIn table, IntIn rows,
    const StridedMatrixIn& joint_jacobians, MatrixIn bodies, MatrixIn solids, IntMatrixIn pairs,
    MatrixOut pair_state, const BoolMatrixIn& support, VectorIn settings, MatrixOut work,
    MatrixOut A, VectorOut bound, IntOut active, VectorOut state) {
  const Index n = q.size(), total = pairs.rows(), count_bodies = bodies.rows();
  require(qdot.size() >= n && (previous_qdot.size() == 0 || previous_qdot.size() >= n),
          "_check: qdot, previous_qdot (n,)");
  const double influence = settings[0], approach_speed = settings[1], far = settings[2];
  const double* acceleration = settings.data() + 3;
  double* last_q = state.data();
  double* group_min = state.data() + n;
  double* moved = state.data() + n + 4;
  for (Index k = 0; k < count_bodies; ++k) {  // how far each body can have moved since
    double motion = 0.0;
    for (Index col = 0; col < n; ++col)
      motion += std::fabs(q[col] - last_q[col]) * bodies(k, 7 + col);
    moved[k] = std::isfinite(motion) ? motion : INF;
  }
  for (Index col = 0; col < n; ++col) last_q[col] = q[col];
  pair_distances(table, rows, bodies, solids, pairs, pair_state, influence + far, work, moved);
  const Vector zeros = Vector::Zero(previous_qdot.size() ? 0 : n);
  const double* previous = previous_qdot.size() ? previous_qdot.data() : zeros.data();
  double stop_time = dt;
  for (Index col = 0; col < n; ++col) {
    if (acceleration[col] == 0.0) zero_division();
    stop_time = py_max(stop_time, 0.5 * std::fabs(previous[col]) / acceleration[col] + dt);
  }
  int64_t count = 0, closest = 0;
  double closest_gap = INF;
  bool violated = false;
  for (int i = 0; i < 4; ++i) group_min[i] = INF;
  for (Index p = 0; p < total; ++p) {
    const double d = work(p, 0), allowance = pair_state(p, 0);
    const int64_t group = pairs(p, 3);
    group_min[group] = py_min(group_min[group], d);
    if (d - allowance < closest_gap) closest = p, closest_gap = d - allowance;
    if (d - allowance >= influence + far) continue;
    double* row = &A(count, 0);
    rate_row(joint_jacobians, pairs.row(p).data(), support, &work(p, 1), &work(p, 7), row,
             A.cols());
    double rate = 0.0, planned = 0.0;
    for (Index col = 0; col < n; ++col) {
      planned += row[col] * qdot[col];
      rate += row[col] * previous[col];
    }
    const double d_s = allowance + py_max(-rate, 0.0) * stop_time;
    const double gap = d - d_s;
    if (gap >= influence) continue;
    if (influence == 0.0) zero_division();
    bound[count] = -approach_speed * py_max(gap, 0.0) / influence;
    violated |= planned < bound[count] - RATE_TOLERANCE;
    active[count] = p;
    ++count;
  }
  return {count, closest, violated};
}
}  // namespace robin

void bind_safety(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.def("_null_projector", &null_projector, arg("jac"), arg("free"),
        "The null-space projector N = F - J_f^T (J_f J_f^T)^+ J_f (n, n) of ``jac`` (m, n) "
        "over the ``free`` joints.");
  m.def("_least_change", &least_change, arg("G"), arg("need"), arg("lam"),
        "The least-norm y (n,) with G y >= need (k,) by Hildreth's method (``lam`` (k,) "
        "updated in place).");
  m.def(
      "_pair_distances",
      [](MatrixIn table, IntIn rows, MatrixIn bodies, MatrixIn solids, IntMatrixIn pairs,
         MatrixOut pair_state, double far, MatrixOut work, VectorIn moved) {
        require(moved.size() >= bodies.rows(), "_pair_distances: moved (B,)");
        check_pairs(table.rows(), table.cols(), rows, bodies, solids, pairs, pair_state, work);
        pair_distances(table, rows, bodies, solids, pairs, pair_state, far, work, moved.data());
      },
      arg("table"), arg("rows"), arg("bodies"), arg("solids"), arg("pairs"), arg("pair_state"),
      arg("far"), arg("work"), arg("moved"),
      "Writes into ``work`` (pairs, 10) the distance, witnesses and normal of every pair.");
  m.def("_rate_rows", &rate_rows, arg("joint_jacobians"), arg("pairs"), arg("support"),
        arg("witness"), arg("normals"), arg("out"),
        "d(distance)/dq of every pair into ``out`` (pairs, n).");
  m.def(
      "_check",
      [](VectorIn q, VectorIn qdot, VectorIn previous_qdot, double dt, MatrixIn table,
         IntIn rows, const StridedMatrixIn& joint_jacobians, MatrixIn bodies, MatrixIn solids,
         IntMatrixIn pairs, MatrixOut pair_state, const BoolMatrixIn& support,
         VectorIn settings, MatrixOut work, MatrixOut A, VectorOut bound, IntOut active,
         VectorOut state) {
        check_damper_tables(q.size(), table.rows(), table.cols(), rows, joint_jacobians,
                            bodies, solids, pairs, pair_state, support, settings, work, A,
                            bound, active.size(), state);
        return dampers(q, qdot, previous_qdot, dt, table, rows, joint_jacobians, bodies,
                       solids, pairs, pair_state, support, settings, work, A, bound, active,
                       state);
      },
      arg("q"), arg("qdot"), arg("previous_qdot"), arg("dt"),
        arg("table"), arg("rows"), arg("joint_jacobians"), arg("bodies"), arg("solids"),
        arg("pairs"), arg("pair_state"), arg("support"), arg("settings"), arg("work"), arg("A"),
        arg("bound"), arg("active"), arg("state"),
        "The velocity dampers of one step written into the buffers; returns (k, closest, "
        "violated).");
}
