// Types shared by the parts of the core: numpy arrays (C order, float64) seen as Eigen
// row-major matrices without copies, and nanobind's n-d arrays for 3-index data.
#pragma once
#include <Eigen/Core>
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
using Array3In = nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using Array3Out = nb::ndarray<double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
}  // namespace robin
