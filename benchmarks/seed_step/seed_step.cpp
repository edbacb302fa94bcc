// seed_step: the report's seed JOG step (benchmarks/matlab_style.py) in C++, a measuring stick.
//
// A line-by-line port of MatlabStyleJog.step: the developed-view Jacobian of eq. (21), the
// pseudo-inverse of eq. (11) by SVD (as np.linalg.pinv, rcond 1e-15), the objective gradient
// of eq. (23)-(29) (heights, points and links inside the obstacles' reach, the C1 margin
// form) and the null-space term (I - J^+ J) k0 dw/dq. The kinematics are Pinocchio's
// (computeJointJacobians + updateFramePlacements, then the LOCAL_WORLD_ALIGNED Jacobians of
// the task frame ``ee`` and of the extremal frames dh_4, dh_6, ..., dh_n), the same frames the
// numpy baseline builds from its D-H products. No damping, no joint limits, no error feedback,
// no 3D safety layer: the report's step alone. The work arrays are allocated once.
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SVD>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#if __has_include(<pinocchio/serialization/model.hpp>)
#include <pinocchio/serialization/model.hpp>  // Pinocchio 3
#else
#include <pinocchio/serialization.hpp>  // Pinocchio 4: one header
#endif

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

namespace nb = nanobind;
using Eigen::Index;
using Vector = Eigen::VectorXd;
using Vector3 = Eigen::Vector3d;
using Matrix3x = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using Matrix4x = Eigen::Matrix<double, 4, Eigen::Dynamic>;
using Matrixx4 = Eigen::Matrix<double, Eigen::Dynamic, 4>;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace {

const double PI = 3.141592653589793;  // math.pi

// Python's float %: the result has the divisor's sign
double py_mod(double a, double b) {
  double r = std::fmod(a, b);
  if (r != 0.0) {
    if ((b < 0.0) != (r < 0.0)) r += b;
  } else {
    r = std::copysign(0.0, b);
  }
  return r;
}

// an arc-length difference the short way round the pipe, in [-pi R, pi R)
double wrap(double dl, double R) { return py_mod(dl + PI * R, 2 * PI * R) - PI * R; }

struct Obstacle {
  double l, z, radius, weight;
};

class SeedStep {
 public:
  SeedStep(const std::string& model_text, double pipe_radius, const RowMatrix& obstacles,
           double h_star, const Vector& height_weights, const Vector& obstacle_weights,
           double margin, double null_space_gain, const std::string& task_frame,
           const std::vector<std::string>& point_frames)
      : R_(pipe_radius), h_star_(h_star), margin_(margin), k0_(null_space_gain) {
    model_.loadFromString(model_text);
    data_ = pinocchio::Data(model_);
    n_ = model_.nv;
    if (model_.nq != model_.nv) throw std::invalid_argument("seed_step: nq != nv");
    ee_ = frame(task_frame);
    std::vector<std::string> names = point_frames;
    if (names.empty()) {  // eq. (22): dh_4, dh_6, dh_8, ..., dh_{n-3}, dh_n
      names = {"dh_4", "dh_6"};
      for (int k = 8; k < n_ - 2; k += 2) names.push_back("dh_" + std::to_string(k));
      names.push_back("dh_" + std::to_string(n_));
    }
    for (const auto& name : names) points_.push_back(frame(name));
    const Index P = static_cast<Index>(points_.size());
    k2_ = broadcast(height_weights, P, "height_weights");
    k1_ = broadcast(obstacle_weights, P, "obstacle_weights");
    if (obstacles.size() > 0 && obstacles.cols() != 4)
      throw std::invalid_argument("seed_step: obstacles are rows (l, z, radius, weight)");
    for (Index j = 0; j < obstacles.rows(); ++j)
      obstacles_.push_back({obstacles(j, 0), obstacles(j, 1), obstacles(j, 2), obstacles(j, 3)});
    J_.setZero(6, n_);
    Jk_.setZero(6, n_);
    Jbar_.resize(4, n_);
    stacked_.resize(6, n_);
    Jpinv_.resize(n_, 4);
    Vs_.resize(n_, 4);
    projector_.resize(n_, n_);
    F_.resize(P);
    dF_.assign(P, Matrix3x::Zero(3, n_));
    grad_.resize(n_);
    qdot_.resize(n_);
    q_next_.resize(n_);
    eye_.setIdentity(n_, n_);
    svd_ = Eigen::JacobiSVD<Matrix4x>(4, n_, Eigen::ComputeThinU | Eigen::ComputeThinV);
  }

  int nq() const { return n_; }
  std::vector<std::string> frames() const {
    std::vector<std::string> out{model_.frames[ee_].name};
    for (auto f : points_) out.push_back(model_.frames[f].name);
    return out;
  }

  // qdot = J^+ xdot + (I - J^+ J) k0 dw/dq for xdot = [dl, dz, dh, dalpha] (eq. 11)
  void compute(const Eigen::Ref<const Vector>& q, const Eigen::Ref<const Vector>& xdot) {
    if (q.size() != n_ || xdot.size() != 4)
      throw std::invalid_argument("seed_step: q has nq entries, xdot 4 (l, z, h, alpha)");
    // kinematics: forward kinematics and the joint Jacobians (Pinocchio)
    pinocchio::computeJointJacobians(model_, data_, q);
    pinocchio::updateFramePlacements(model_, data_);
    J_.setZero();
    pinocchio::getFrameJacobian(model_, data_, ee_, pinocchio::LOCAL_WORLD_ALIGNED, J_);
    developed_view_jacobian(data_.oMf[ee_].translation(), data_.oMf[ee_].rotation().col(2));
    // np.linalg.pinv: SVD, singular values below 1e-15 max(s) dropped
    svd_.compute(Jbar_);
    const auto& s = svd_.singularValues();
    const double cutoff = 1e-15 * s.maxCoeff();
    Eigen::Vector4d sinv;
    for (int i = 0; i < 4; ++i) sinv[i] = s[i] > cutoff ? 1.0 / s[i] : 0.0;
    Vs_.noalias() = svd_.matrixV() * sinv.asDiagonal();
    Jpinv_.noalias() = Vs_ * svd_.matrixU().transpose();
    objective_gradient();
    qdot_.noalias() = Jpinv_ * xdot;
    projector_ = eye_;  // I - J^+ J
    projector_.noalias() -= Jpinv_ * Jbar_;
    qdot_.noalias() += projector_ * (k0_ * grad_);
  }

  // q + qdot dt, and qdot
  std::tuple<Vector, Vector> step(const Eigen::Ref<const Vector>& q,
                                  const Eigen::Ref<const Vector>& xdot, double dt) {
    compute(q, xdot);
    q_next_.noalias() = q + qdot_ * dt;
    return {q_next_, qdot_};
  }

  Vector qdot(const Eigen::Ref<const Vector>& q, const Eigen::Ref<const Vector>& xdot) {
    compute(q, xdot);
    return qdot_;
  }

  Vector gradient(const Eigen::Ref<const Vector>& q) {
    pinocchio::computeJointJacobians(model_, data_, q);
    pinocchio::updateFramePlacements(model_, data_);
    objective_gradient();
    return grad_;
  }

  // repeats batches of `batch` steps cycling over the rows of qs / xdots, timed in C++:
  // the mean seconds per step of each batch (steady_clock)
  std::vector<double> time_steps(const Eigen::Ref<const RowMatrix>& qs,
                                 const Eigen::Ref<const RowMatrix>& xdots, double dt,
                                 int repeats, int batch) {
    const Index K = qs.rows();
    if (K == 0 || xdots.rows() != K || qs.cols() != n_ || xdots.cols() != 4)
      throw std::invalid_argument("seed_step: qs (K, nq) and xdots (K, 4), K > 0");
    if (batch <= 0) batch = static_cast<int>(K);
    std::vector<Vector> q(K), xdot(K);  // contiguous copies, as the Python calls get
    for (Index k = 0; k < K; ++k) {
      q[k] = qs.row(k).transpose();
      xdot[k] = xdots.row(k).transpose();
    }
    nb::gil_scoped_release release;
    std::vector<double> out;
    out.reserve(repeats);
    double sink = 0.0;
    Index i = 0;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int b = 0; b < batch; ++b) {
        compute(q[i], xdot[i]);
        q_next_.noalias() = q[i] + qdot_ * dt;
        sink += q_next_[0];
        i = (i + 1) % K;
      }
      const auto t1 = std::chrono::steady_clock::now();
      out.push_back(std::chrono::duration<double>(t1 - t0).count() / batch);
    }
    sink_ = sink;
    return out;
  }

 private:
  pinocchio::FrameIndex frame(const std::string& name) const {
    if (!model_.existFrame(name)) throw std::invalid_argument("seed_step: no frame " + name);
    return model_.getFrameId(name);
  }

  static Vector broadcast(const Vector& v, Index P, const char* what) {
    if (v.size() == 1) return Vector::Constant(P, v[0]);
    if (v.size() != P)
      throw std::invalid_argument(std::string("seed_step: ") + what + ": 1 or P numbers");
    return v;
  }

  // (l, z, h) of a point and d(l, z, h)/dO, the first rows of eq. (20)
  void developed_view(const Vector3& O, Vector3& F, Eigen::Matrix3d& G) const {
    const double x = O[0], y = O[1];
    const double rho = std::sqrt(x * x + y * y);
    const double rho2 = rho * rho;
    F << R_ * std::atan2(y, x), O[2], rho - R_;
    G << -R_ * y / rho2, R_ * x / rho2, 0.0,  //
        0.0, 0.0, 1.0,                        //
        x / rho, y / rho, 0.0;
  }

  // J_bar (4 x n) of the task frame (eq. 21), from its LWA Jacobian J_
  void developed_view_jacobian(const Vector3& O, const Vector3& zax) {
    const double x = O[0], y = O[1];
    const double zx = zax[0], zy = zax[1], zz = zax[2];
    const double rho = std::sqrt(x * x + y * y);
    const double rho2 = rho * rho;
    Vector3 F;
    Eigen::Matrix3d G;
    developed_view(O, F, G);
    // alpha = atan2(zz, c), c = (-y zx + x zy) / rho
    const double c = (-y * zx + x * zy) / rho;
    const double n2 = zz * zz + c * c;
    const Vector3 dc_dO(zy / rho - c * x / rho2, -zx / rho - c * y / rho2, 0.0);
    const Vector3 dc_dz(-y / rho, x / rho, 0.0);
    const Vector3 dz_dz(0.0, 0.0, 1.0);
    Eigen::Matrix<double, 4, 6> dFdX = Eigen::Matrix<double, 4, 6>::Zero();
    dFdX.block<3, 3>(0, 0) = G;
    dFdX.block<1, 3>(3, 0) = (-zz * dc_dO / n2).transpose();
    dFdX.block<1, 3>(3, 3) = ((c * dz_dz - zz * dc_dz) / n2).transpose();
    // dX/dt = [v; omega x z]
    stacked_.topRows<3>() = J_.topRows<3>();
    for (Index i = 0; i < n_; ++i)
      stacked_.col(i).tail<3>() = Vector3(J_.col(i).tail<3>()).cross(zax);
    Jbar_.noalias() = dFdX * stacked_;
  }

  // d f / d(d^2) of an active obstacle term: 1 (report), or the C1 margin form's
  double slope(double d2, double reach2, double r) const {
    if (margin_ == 0.0) return 1.0;
    return 2.0 * (reach2 - d2) / (reach2 - r * r);
  }

  // dw/dq (n) of eq. (30) into grad_
  void objective_gradient() {
    const Index P = static_cast<Index>(points_.size());
    Eigen::Matrix3d G;
    for (Index i = 0; i < P; ++i) {
      const auto f = points_[i];
      Jk_.setZero();
      pinocchio::getFrameJacobian(model_, data_, f, pinocchio::LOCAL_WORLD_ALIGNED, Jk_);
      developed_view(data_.oMf[f].translation(), F_[i], G);
      dF_[i].noalias() = G * Jk_.topRows<3>();  // d(l, z, h)/dq, 3 x n
    }
    grad_.setZero();
    // w2 (eq. 23, 24): heights
    for (Index i = 0; i < P; ++i) grad_ -= k2_[i] * (F_[i][2] - h_star_) * dF_[i].row(2).transpose();
    for (const auto& o : obstacles_) {
      const double reach2 = (o.radius + margin_) * (o.radius + margin_);
      // w1 (eq. 25, 26): points inside the circle
      for (Index i = 0; i < P; ++i) {
        const double dl = wrap(F_[i][0] - o.l, R_);
        const double dz = F_[i][1] - o.z;
        const double d2 = dl * dl + dz * dz;
        if (d2 < reach2) {
          const double s = slope(d2, reach2, o.radius);
          grad_ += o.weight * k1_[i] * s * (dl * dF_[i].row(0) + dz * dF_[i].row(1)).transpose();
        }
      }
      // w3 (eq. 27-29): links whose closest point is on the segment and inside
      for (Index i = 0; i + 1 < P; ++i) {
        const double sl = wrap(F_[i + 1][0] - F_[i][0], R_);
        const double sz = F_[i + 1][1] - F_[i][1];
        const double al = wrap(F_[i][0] - o.l, R_);
        const double az = F_[i][1] - o.z;
        const double L2 = sl * sl + sz * sz;
        const double k = L2 > 0 ? -(al * sl + az * sz) / L2 : 0.0;
        if (k < 0.0 || k > 1.0) continue;
        const double Xl = al + k * sl;
        const double Xz = az + k * sz;
        const double link2 = Xl * Xl + Xz * Xz;
        if (link2 < reach2) {
          const double s = slope(link2, reach2, o.radius);
          // dX = (1 - k) dF_i[0:2] + k dF_{i+1}[0:2]
          const auto dXl = (1 - k) * dF_[i].row(0) + k * dF_[i + 1].row(0);
          const auto dXz = (1 - k) * dF_[i].row(1) + k * dF_[i + 1].row(1);
          grad_ += o.weight * k1_[i] * s * (Xl * dXl + Xz * dXz).transpose();
        }
      }
    }
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  int n_ = 0;
  double R_, h_star_, margin_, k0_;
  pinocchio::FrameIndex ee_ = 0;
  std::vector<pinocchio::FrameIndex> points_;
  Vector k1_, k2_;
  std::vector<Obstacle> obstacles_;
  // work space
  Matrix6x J_, Jk_, stacked_;
  Matrix4x Jbar_;
  Matrixx4 Jpinv_, Vs_;
  std::vector<Vector3> F_;
  std::vector<Matrix3x> dF_;
  Vector grad_, qdot_, q_next_;
  Eigen::MatrixXd eye_, projector_;
  Eigen::JacobiSVD<Matrix4x> svd_;
  volatile double sink_ = 0.0;
};

}  // namespace

NB_MODULE(seed_step, m) {
  m.doc() =
      "The report's seed JOG step (benchmarks/matlab_style.py) in C++ with Pinocchio and Eigen: "
      "a measuring stick for the benchmarks";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  nb::class_<SeedStep>(m, "SeedStep")
      .def(nb::init<const std::string&, double, const RowMatrix&, double, const Vector&,
                    const Vector&, double, double, const std::string&,
                    const std::vector<std::string>&>(),
           nb::arg("model_text"), nb::arg("pipe_radius"), nb::arg("obstacles"),
           nb::arg("h_star") = 0.08, nb::arg("height_weights") = Vector::Ones(1),
           nb::arg("obstacle_weights") = Vector::Ones(1), nb::arg("margin") = 0.02,
           nb::arg("null_space_gain") = 1.0, nb::arg("task_frame") = "ee",
           nb::arg("points") = std::vector<std::string>{},
           "model_text: pinocchio Model.saveToString(); obstacles: (N, 4) rows l, z, radius, "
           "weight; the weights: 1 or P numbers; points: the extremal frames (default dh_4, "
           "dh_6, ..., dh_n)")
      .def_prop_ro("nq", &SeedStep::nq)
      .def_prop_ro("frames", &SeedStep::frames, "the task frame, then the extremal frames")
      .def("step", &SeedStep::step, nb::arg("q"), nb::arg("xdot"), nb::arg("dt"),
           "(q + qdot dt, qdot) for xdot = (l, z, h, alpha) rates")
      .def("qdot", &SeedStep::qdot, nb::arg("q"), nb::arg("xdot"))
      .def("gradient", &SeedStep::gradient, nb::arg("q"), "dw/dq (eq. 30)")
      .def("time_steps", &SeedStep::time_steps, nb::arg("qs"), nb::arg("xdots"), nb::arg("dt"),
           nb::arg("repeats"), nb::arg("batch") = 0,
           "repeats batches of batch steps (default: one pass over the rows) timed in C++: "
           "the mean seconds per step of each batch");
}
