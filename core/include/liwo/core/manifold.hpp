#pragma once
// Ceres parameter blocks of a NavState and the right-perturbation quaternion manifold.
//
// Convention for every residual in liwo (so the analytic Jacobians of all cost functions agree):
//   a state is five blocks: p[3], q[4] (Eigen order x, y, z, w; IMU -> world), v[3], ba[3], bg[3].
//   q is updated on the right: q ⊕ δ = q ⊗ Exp(δ). Its PlusJacobian is [I3; 0] (4x3), so a cost function writes
//   its Jacobian with respect to the 3-vector δ into the first three columns of its 4-column block and zeros the
//   fourth (the same arrangement VINS-Mono uses). Numeric tests perturb q by Exp(δ) on the right.
#include <ceres/manifold.h>

#include "liwo/core/so3.hpp"
#include "liwo/core/types.hpp"

namespace liwo {

class RightQuaternionManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 4; }
  int TangentSize() const override { return 3; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const Eigen::Map<const Eigen::Quaterniond> q(x);
    const Eigen::Map<const Eigen::Vector3d> d(delta);
    Eigen::Map<Eigen::Quaterniond> out(x_plus_delta);
    out = (q * so3::expQ(d)).normalized();
    return true;
  }
  bool PlusJacobian(const double* /*x*/, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 4, 3, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    J.topRows<3>().setIdentity();
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    const Eigen::Map<const Eigen::Quaterniond> qy(y), qx(x);
    Eigen::Map<Eigen::Vector3d> out(y_minus_x);
    out = so3::logQ(qx.conjugate() * qy);
    return true;
  }
  bool MinusJacobian(const double* /*x*/, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    J.leftCols<3>().setIdentity();
    return true;
  }
};

// The five Ceres parameter blocks of one NavState, in the layout above. Residuals take pointers into these.
struct StateBlocks {
  double p[3] = {0, 0, 0};
  double q[4] = {0, 0, 0, 1};  // x, y, z, w
  double v[3] = {0, 0, 0};
  double ba[3] = {0, 0, 0};
  double bg[3] = {0, 0, 0};
  int64_t t_ns = 0;

  static StateBlocks fromState(const NavState& x) {
    StateBlocks b;
    b.t_ns = x.t_ns;
    Eigen::Map<Eigen::Vector3d>(b.p) = x.p;
    Eigen::Map<Eigen::Quaterniond>(b.q) = x.q.normalized();
    Eigen::Map<Eigen::Vector3d>(b.v) = x.v;
    Eigen::Map<Eigen::Vector3d>(b.ba) = x.ba;
    Eigen::Map<Eigen::Vector3d>(b.bg) = x.bg;
    return b;
  }
  NavState toState() const {
    NavState x;
    x.t_ns = t_ns;
    x.p = Eigen::Map<const Eigen::Vector3d>(p);
    x.q = Eigen::Map<const Eigen::Quaterniond>(q).normalized();
    x.v = Eigen::Map<const Eigen::Vector3d>(v);
    x.ba = Eigen::Map<const Eigen::Vector3d>(ba);
    x.bg = Eigen::Map<const Eigen::Vector3d>(bg);
    return x;
  }
};

}  // namespace liwo
