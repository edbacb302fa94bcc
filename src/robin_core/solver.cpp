// The numerical core of a JOG step (robin_pin/solver.py), loop for loop as the numba
// kernels it replaces (same operation order, so the same rounding).
#include "solver.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace robin {
namespace {

using Index = Eigen::Index;

// The indices of the true entries of a mask, ascending (np.flatnonzero).
IntVector flatnonzero(BoolIn mask) {
  IntVector out(mask.cast<int64_t>().sum());
  Index k = 0;
  for (Index i = 0; i < mask.size(); ++i)
    if (mask[i]) out[k++] = i;
  return out;
}

void check_columns(IntIn columns, Index n) {
  for (Index k = 0; k < columns.size(); ++k)
    if (columns[k] < 0 || columns[k] >= n) throw std::out_of_range("column index out of range");
}

// numba's float ordering for sorts: NaN last.
inline bool lt_floats(double a, double b) { return std::isnan(b) || a < b; }

// np.argsort(a) (kind "quicksort") as numba implements it: insertion sort below 15
// entries, median-of-three quicksort above (so ties come out in numba's order); here of
// the diagonal of the square `a`, into r.
void argsort_diagonal(const Matrix& a, IntVector& r) {
  const Index size = a.rows();
  r.resize(size);
  for (Index i = 0; i < size; ++i) r[i] = i;
  if (size < 2) return;
  auto insertion_sort = [&](Index low, Index high) {
    for (Index i = low + 1; i <= high; ++i) {
      const Index k = r[i];
      const double v = a(k, k);
      Index j = i;
      while (j > low && lt_floats(v, a(r[j - 1], r[j - 1]))) {
        r[j] = r[j - 1];
        --j;
      }
      r[j] = k;
    }
  };
  if (size < 15) return insertion_sort(0, size - 1);  // no stack needed
  auto partition = [&](Index low, Index high) {
    const Index mid = (low + high) >> 1;
    if (lt_floats(a(r[mid], r[mid]), a(r[low], r[low]))) std::swap(r[low], r[mid]);
    if (lt_floats(a(r[high], r[high]), a(r[mid], r[mid]))) std::swap(r[high], r[mid]);
    if (lt_floats(a(r[mid], r[mid]), a(r[low], r[low]))) std::swap(r[low], r[mid]);
    const double pivot = a(r[mid], r[mid]);
    std::swap(r[high], r[mid]);
    Index i = low, j = high - 1;
    while (true) {
      while (i < high && lt_floats(a(r[i], r[i]), pivot)) ++i;
      while (j >= low && lt_floats(pivot, a(r[j], r[j]))) --j;
      if (i >= j) break;
      std::swap(r[i], r[j]);
      ++i;
      --j;
    }
    std::swap(r[i], r[high]);
    return i;
  };
  std::vector<std::pair<Index, Index>> stack{{0, size - 1}};
  while (!stack.empty()) {
    auto [low, high] = stack.back();
    stack.pop_back();
    while (high - low >= 15) {
      const Index i = partition(low, high);
      if (high - i > i - low) {  // push the larger part
        if (high > i) stack.emplace_back(i + 1, high);
        high = i - 1;
      } else {
        if (i > low) stack.emplace_back(low, i - 1);
        low = i + 1;
      }
    }
    insertion_sort(low, high);
  }
}

// Cyclic Jacobi rotations of the symmetric d (m, m) in place: d becomes diagonal (the
// eigenvalues), v (m, m) the product of the rotations (the eigenvectors, columns), and
// order the eigenvalues' indices ascending.
void jacobi(Matrix& d, Matrix& v, IntVector& order) {
  const Index m = d.rows();
  v.setIdentity(m, m);
  for (int sweep = 0; sweep < 60; ++sweep) {
    bool rotated = false;
    for (Index p = 0; p + 1 < m; ++p) {
      for (Index r = p + 1; r < m; ++r) {
        const double apr = d(p, r);
        // negligible against both diagonal entries: zero (relative accuracy kept)
        if (apr == 0.0 || std::abs(apr) <= 1e-18 * std::sqrt(std::abs(d(p, p) * d(r, r)))) {
          d(p, r) = d(r, p) = 0.0;
          continue;
        }
        rotated = true;
        const double theta = (d(r, r) - d(p, p)) / (2.0 * apr);
        double t = 1.0 / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        if (theta < 0.0) t = -t;
        const double c = 1.0 / std::sqrt(t * t + 1.0);
        const double s = t * c;
        d(p, p) -= t * apr;  // the rotation G^T d G that zeroes d(p, r)
        d(r, r) += t * apr;
        d(p, r) = d(r, p) = 0.0;
        for (Index k = 0; k < m; ++k) {
          if (k != p && k != r) {
            const double dkp = d(k, p), dkr = d(k, r);
            d(k, p) = d(p, k) = c * dkp - s * dkr;
            d(k, r) = d(r, k) = s * dkp + c * dkr;
          }
        }
        for (Index k = 0; k < m; ++k) {
          const double vkp = v(k, p), vkr = v(k, r);
          v(k, p) = c * vkp - s * vkr;
          v(k, r) = s * vkp + c * vkr;
        }
      }
    }
    if (!rotated) break;
  }
  argsort_diagonal(d, order);
}

// jac[:, col] . weights, summed in order (the caller keeps col and the sizes in range)
inline double dot_column(const MatrixIn& jac, Index col, const VectorIn& weights) {
  double total = 0.0;
  for (Index a = 0; a < weights.size(); ++a) total += jac(a, col) * weights[a];
  return total;
}

}  // namespace

std::tuple<Vector, Matrix> symmetric_eigen(MatrixIn matrix) {
  const Index m = matrix.rows();
  require(matrix.cols() == m, "symmetric_eigen: the matrix must be square");
  Matrix d = matrix, v;
  IntVector order;
  jacobi(d, v, order);
  Vector sorted(m);
  Matrix vectors(m, m);
  for (Index k = 0; k < m; ++k) {
    sorted[k] = d(order[k], order[k]);
    vectors.col(k) = v.col(order[k]);
  }
  return {sorted, vectors};
}

Matrix gram(MatrixIn jac, IntIn columns, VectorIn metric, double damping) {
  const Index m = jac.rows();
  require(metric.size() == jac.cols(), "_gram: metric must have one entry per column of jac");
  check_columns(columns, jac.cols());
  Matrix out(m, m);
  for (Index a = 0; a < m; ++a) {
    for (Index b = a; b < m; ++b) {
      double total = 0.0;
      for (Index k = 0; k < columns.size(); ++k) {
        const Index col = columns[k];
        total += jac(a, col) * jac(b, col) * metric[col];
      }
      out(a, b) = out(b, a) = total;
    }
    out(a, a) += damping * damping;
  }
  return out;
}

std::tuple<Matrix, double, double> damped_inverse(MatrixIn jac, IntIn columns, VectorIn metric,
                                                  double threshold, double max_damping) {
  const Index m = jac.rows();
  require(m > 0, "damped_inverse: jac has no rows");
  Matrix d = gram(jac, columns, metric, 0.0), v;  // d: the eigenvalues, v: the vectors
  IntVector order;
  jacobi(d, v, order);
  const double sigma_min = std::sqrt(py_max(d(order[0], order[0]), 0.0));
  double damping = 0.0;
  if (sigma_min < threshold) {
    const double ratio = sigma_min / threshold;
    damping = max_damping * std::sqrt(1.0 - ratio * ratio);
  }
  for (Index k = 0; k < m; ++k) {  // + lambda^2, in place
    double& shifted = d(k, k);
    shifted += damping * damping;
    if (shifted <= 0.0) shifted = std::numeric_limits<double>::infinity();
  }
  Matrix inverse(m, m);  // symmetric: each entry summed once
  for (Index a = 0; a < m; ++a) {
    for (Index b = a; b < m; ++b) {
      double total = 0.0;
      for (Index k = 0; k < m; ++k) {
        const Index j = order[k];  // ascending
        total += v(a, j) * v(b, j) / d(j, j);
      }
      inverse(a, b) = inverse(b, a) = total;
    }
  }
  return {inverse, sigma_min, damping};
}

std::tuple<Matrix, double, double> damped_inverse(MatrixIn jac, BoolIn columns, VectorIn metric,
                                                  double threshold, double max_damping) {
  require(columns.size() == jac.cols(), "damped_inverse: the mask must have one entry per column");
  return damped_inverse(jac, IntIn(flatnonzero(columns)), metric, threshold, max_damping);
}

Matrix unweighted(MatrixIn jac, IntIn columns, double damping) {
  const Index m = jac.rows();
  const Matrix g = gram(jac, columns, Vector::Ones(jac.cols()), damping);
  Matrix lower = Matrix::Zero(m, m);
  for (Index i = 0; i < m; ++i) {
    for (Index j = 0; j <= i; ++j) {
      double total = g(i, j);
      for (Index k = 0; k < j; ++k) total -= lower(i, k) * lower(j, k);
      if (i == j) {
        if (total <= 1e-14 * py_max(g(i, i), 1e-300)) return Matrix(0, 0);
        lower(i, i) = std::sqrt(total);
      } else {
        lower(i, j) = total / lower(j, j);
      }
    }
  }
  Matrix inverse_lower = Matrix::Zero(m, m);  // L^-1, then (L L^T)^-1 = L^-T L^-1
  for (Index i = 0; i < m; ++i) {
    inverse_lower(i, i) = 1.0 / lower(i, i);
    for (Index j = 0; j < i; ++j) {
      double total = 0.0;
      for (Index k = j; k < i; ++k) total -= lower(i, k) * inverse_lower(k, j);
      inverse_lower(i, j) = total / lower(i, i);
    }
  }
  Matrix out = Matrix::Zero(m, m);
  for (Index a = 0; a < m; ++a) {
    for (Index b = 0; b < m; ++b) {
      double total = 0.0;
      for (Index k = std::max(a, b); k < m; ++k) total += inverse_lower(k, a) * inverse_lower(k, b);
      out(a, b) = total;
    }
  }
  return out;
}

Vector times(MatrixIn matrix, VectorIn vector) {
  const Index m = vector.size();
  require(matrix.rows() >= m && matrix.cols() >= m, "_times: matrix smaller than the vector");
  Vector out = Vector::Zero(m);
  for (Index a = 0; a < m; ++a)
    for (Index b = 0; b < m; ++b) out[a] += matrix(a, b) * vector[b];
  return out;
}

DampedSolution damped_solve(MatrixIn jac, BoolIn free, VectorIn fixed_qdot, VectorIn command,
                            VectorIn gradient, VectorIn vmax, double threshold,
                            double max_damping, VectorIn metric) {
  const Index m = jac.rows(), n = jac.cols();
  require(free.size() == n && fixed_qdot.size() == n && vmax.size() == n && metric.size() == n,
          "damped_solve: free, fixed_qdot, vmax and metric must have one entry per joint");
  require(command.size() == m, "damped_solve: command must have one entry per task row");
  require(gradient.size() == 0 || gradient.size() == n,
          "damped_solve: gradient must have one entry per joint, or none");
  const IntVector columns = flatnonzero(free);
  Vector rhs = command;
  for (Index col = 0; col < n; ++col)
    if (!free[col])
      for (Index a = 0; a < m; ++a) rhs[a] -= jac(a, col) * fixed_qdot[col];
  DampedSolution out;
  std::tie(out.inverse, out.sigma_min, out.damping) =
      damped_inverse(jac, IntIn(columns), metric, threshold, max_damping);
  Vector task = fixed_qdot;
  Vector weights = times(out.inverse, rhs);
  for (Index col : columns) task[col] = metric[col] * dot_column(jac, col, weights);
  double scale = 1.0;
  for (Index col = 0; col < n; ++col)
    if (std::abs(task[col]) * scale > vmax[col]) scale = vmax[col] / std::abs(task[col]);
  task *= scale;
  out.scale = scale;
  out.beta = 0.0;
  if (gradient.size() == 0) {
    out.qdot = std::move(task);
    return out;
  }
  Matrix weighted_plain;  // the plain inverse when the metric is not 1
  for (Index col : columns) {
    if (metric[col] != 1.0) {  // weighted: the null space needs the plain inverse
      weighted_plain = unweighted(jac, IntIn(columns), out.damping);
      if (weighted_plain.size() == 0)  // singular and undamped: drop that direction, as above
        weighted_plain = std::get<0>(
            damped_inverse(jac, IntIn(columns), Vector::Ones(n), threshold, max_damping));
      break;
    }
  }
  const Matrix& plain = weighted_plain.size() ? weighted_plain : out.inverse;
  Vector moved = Vector::Zero(m);  // J_f g
  for (Index col : columns)
    for (Index a = 0; a < m; ++a) moved[a] += jac(a, col) * gradient[col];
  weights = times(plain, moved);
  Vector projected = Vector::Zero(n);  // (I - J^# J) g on the free joints
  for (Index col : columns) projected[col] = gradient[col] - dot_column(jac, col, weights);
  double beta = 1.0;
  for (Index col : columns) {  // |task + beta null| <= vmax, |task| <= vmax already
    if (projected[col] > 0.0)
      beta = py_min(beta, (vmax[col] - task[col]) / projected[col]);
    else if (projected[col] < 0.0)
      beta = py_min(beta, (vmax[col] + task[col]) / -projected[col]);
  }
  beta = py_max(beta, 0.0);
  for (Index col : columns) task[col] += beta * projected[col];  // task + beta null = qdot
  out.beta = beta;
  out.qdot = std::move(task);
  return out;
}

LimitedSolution solve(VectorIn q, MatrixIn jac, VectorIn command, VectorIn gradient,
                      BoolIn locked, VectorIn lower, VectorIn upper, VectorIn vmax, double dt,
                      double threshold, double max_damping, VectorIn metric) {
  const Index m = jac.rows(), n = jac.cols();
  require(q.size() == n && locked.size() == n && lower.size() == n && upper.size() == n,
          "solve: q, locked, lower and upper must have one entry per joint");
  BoolVector fixed = locked;
  LimitedSolution out;
  out.limited = BoolVector::Constant(n, false);
  out.qdot = Vector::Zero(n);
  out.free = fixed.array() == false;
  out.inverse = Matrix::Zero(m, m);
  out.sigma_min = out.damping = out.beta = 0.0;
  out.scale = 1.0;
  for (Index attempt = 0; attempt < n + 1; ++attempt) {
    if (attempt) out.free = fixed.array() == false;
    DampedSolution s = damped_solve(jac, out.free, out.qdot, command, gradient, vmax, threshold,
                                    max_damping, metric);
    out.qdot = std::move(s.qdot);
    out.inverse = std::move(s.inverse);
    out.sigma_min = s.sigma_min;
    out.damping = s.damping;
    out.scale = s.scale;
    out.beta = s.beta;
    bool crossed = false;
    for (Index i = 0; i < n; ++i) {
      const double step = q[i] + out.qdot[i] * dt;
      if ((step > upper[i] || step < lower[i]) && out.free[i]) {
        out.qdot[i] = (py_min(py_max(step, lower[i]), upper[i]) - q[i]) / dt;
        fixed[i] = out.limited[i] = crossed = true;
      }
    }
    if (!crossed) break;
  }
  out.q_next.resize(n);
  out.promised = Vector::Zero(m);
  out.reach = 0.0;
  out.movable = out.any_limited = false;
  for (Index col = 0; col < n; ++col) {
    const double dq = out.qdot[col] * dt;
    out.q_next[col] = py_min(py_max(q[col] + dq, lower[col]), upper[col]);
    for (Index a = 0; a < m; ++a) out.promised[a] += jac(a, col) * dq;
    out.reach = py_max(out.reach, std::abs(dq));
    out.movable |= out.free[col];
    out.any_limited |= out.limited[col];
  }
  return out;
}

std::tuple<Vector, bool> correction(VectorIn q, VectorIn q_next, MatrixIn jac, BoolIn free,
                                    MatrixIn inverse, VectorIn residual, VectorIn lower,
                                    VectorIn upper, VectorIn vlimit, double dt, double reach,
                                    VectorIn metric) {
  const Index n = q.size();
  require(q_next.size() == n && free.size() == n && lower.size() == n && upper.size() == n &&
              vlimit.size() == n && metric.size() == n && jac.cols() >= n,
          "correction: the joint vectors must have one entry per joint");
  const Vector weights = times(inverse, residual);
  Vector corrected = q_next;
  double largest = 0.0;
  for (Index col = 0; col < n; ++col) {
    if (free[col]) {
      const double change = metric[col] * dot_column(jac, col, weights);
      corrected[col] += change;
      largest = py_max(largest, std::abs(change));
    }
  }
  for (Index col = 0; col < n; ++col) {
    const double c = corrected[col];
    if (c > upper[col] || c < lower[col] || std::abs(c - q[col]) > vlimit[col] * dt)
      return {Vector(q_next), false};
  }
  // the Jacobian at q is reused: the next residual is about |change| |dq|
  return {corrected, largest * reach > 1e-11};
}

}  // namespace robin

void bind_solver(nb::module_& m) {
  using namespace robin;
  using nb::arg;
  m.def("symmetric_eigen", &symmetric_eigen, arg("matrix"),
        "Eigenvalues (m,) ascending and orthonormal eigenvectors (m, m) by Jacobi rotations.");
  m.def(
      "damped_inverse",
      [](MatrixIn jac, IntIn columns, VectorIn metric, double threshold, double max_damping) {
        return damped_inverse(jac, columns, metric, threshold, max_damping);
      },
      arg("jac"), arg("columns"), arg("metric"), arg("threshold"), arg("max_damping"),
      "(J M J^T + lambda^2 I)^-1 (m, m) over the joint indices `columns`, sigma_min, lambda.");
  m.def(
      "damped_solve",
      [](MatrixIn jac, BoolIn free, VectorIn fixed_qdot, VectorIn command, VectorIn gradient,
         VectorIn vmax, double threshold, double max_damping, VectorIn metric) {
        DampedSolution s = damped_solve(jac, free, fixed_qdot, command, gradient, vmax,
                                        threshold, max_damping, metric);
        return std::make_tuple(std::move(s.qdot), std::move(s.inverse), s.sigma_min, s.damping,
                               s.scale, s.beta);
      },
      arg("jac"), arg("free"), arg("fixed_qdot"), arg("command"), arg("gradient"), arg("vmax"),
      arg("threshold"), arg("max_damping"), arg("metric"),
      "qdot (n,), inverse (m, m), sigma_min, lambda, s, beta (report eq. 11).");
  m.def("_unweighted", &unweighted, arg("jac"), arg("columns"), arg("damping"),
        "(J J^T + lambda^2 I)^-1 (m, m) by Cholesky, or (0, 0) when singular.");
  m.def(
      "solve",
      [](VectorIn q, MatrixIn jac, VectorIn command, VectorIn gradient, BoolIn locked,
         VectorIn lower, VectorIn upper, VectorIn vmax, double dt, double threshold,
         double max_damping, VectorIn metric) {
        LimitedSolution s = solve(q, jac, command, gradient, locked, lower, upper, vmax, dt,
                                  threshold, max_damping, metric);
        return std::make_tuple(std::move(s.qdot), std::move(s.q_next), std::move(s.limited),
                               std::move(s.free), std::move(s.inverse), s.sigma_min, s.damping,
                               s.scale, s.beta, std::move(s.promised), s.reach, s.movable,
                               s.any_limited);
      },
      arg("q"), arg("jac"), arg("command"), arg("gradient"), arg("locked"), arg("lower"),
      arg("upper"), arg("vmax"), arg("dt"), arg("threshold"), arg("max_damping"), arg("metric"),
      "qdot, q_next, limited, free, inverse, sigma_min, lambda, s, beta, promised, reach, "
      "movable, any_limited.");
  m.def("correction", &correction, arg("q"), arg("q_next"), arg("jac"), arg("free"),
        arg("inverse"), arg("residual"), arg("lower"), arg("upper"), arg("vlimit"), arg("dt"),
        arg("reach"), arg("metric"),
        "One Newton correction of q_next: (configuration (n,), correct again).");
}
