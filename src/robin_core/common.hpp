// Types shared by the parts of the core: numpy arrays (C order, float64) seen as Eigen
// row-major matrices without copies, and nanobind's n-d arrays for 3-index data.
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/tuple.h>

namespace nb = nanobind;

namespace robin {
using Vector = Eigen::VectorXd;
using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using BoolVector = Eigen::Matrix<bool, Eigen::Dynamic, 1>;
using IntVector = Eigen::Matrix<int64_t, Eigen::Dynamic, 1>;
// inputs: read-only views of numpy arrays (no copy for C-contiguous float64)
using VectorIn = Eigen::Ref<const Vector>;
using MatrixIn = Eigen::Ref<const Matrix>;
using BoolIn = Eigen::Ref<const BoolVector>;
using IntIn = Eigen::Ref<const IntVector>;
// outputs written in place
using VectorOut = Eigen::Ref<Vector>;
using MatrixOut = Eigen::Ref<Matrix>;
using BoolOut = Eigen::Ref<BoolVector>;
// (K, 6, n) and similar: C-contiguous float64 arrays of three indices
using BoolMatrix = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using BoolMatrixIn = Eigen::Ref<const BoolMatrix>;
// a matrix of any strides (Pinocchio's column-major data.J without a copy)
using StridedMatrixIn =
    Eigen::Ref<const Eigen::MatrixXd, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;
using Array3In = nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using Array3Out = nb::ndarray<double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;

// An argument check: a ValueError in Python (nanobind translates std::invalid_argument).
inline void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}
inline void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

// Python's max(a, b), min(a, b) (a on ties and when b is NaN), float a % b (the sign of
// the divisor) and round(x) (half to even, through an int64 as numba compiles it: x86's
// conversion gives INT64_MIN for NaN and out of range): the kernels' arithmetic as numba
// compiled it, so that the results are the same to the last bit.
inline double py_max(double a, double b) { return b > a ? b : a; }
inline double py_min(double a, double b) { return b < a ? b : a; }
inline double py_mod(double a, double b) {
  double mod = std::fmod(a, b);
  if (mod != 0.0) {  // or NaN
    if ((b < 0.0) != (mod < 0.0)) mod += b;
  } else {
    mod = b < 0.0 ? -0.0 : 0.0;
  }
  return mod;
}
inline double py_round(double x) {
  const double r = std::nearbyint(x);
  const bool fits = r >= -9223372036854775808.0 && r < 9223372036854775808.0;
  return double(fits ? int64_t(r) : std::numeric_limits<int64_t>::min());
}
// std::out_of_range(message) unless 0 <= index < size.
[[noreturn, gnu::cold]] inline void out_of_range(const char* message) {
  throw std::out_of_range(message);
}
inline void in_range(int64_t index, Eigen::Index size, const char* message) {
  if (index < 0 || index >= size) out_of_range(message);
}

}  // namespace robin
