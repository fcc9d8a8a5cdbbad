#include "liwo/core/motion_prior_factor.hpp"

#include "liwo/core/so3.hpp"

namespace liwo {

bool MotionPriorFactor::Evaluate(double const* const* x, double* residuals, double** jac) const {
  const Eigen::Map<const Eigen::Vector3d> pb(x[0]), pe(x[2]);
  const Eigen::Map<const Eigen::Quaterniond> qb(x[1]), qe(x[3]);
  const Eigen::Matrix3d RbT = qb.toRotationMatrix().transpose();
  const Eigen::Vector3d u = RbT * (pe - pb);
  const Eigen::Quaterniond q_be = qb.conjugate() * qe;
  const Eigen::Vector3d rq = so3::logQ(dq_inv_ * q_be);
  Eigen::Map<Eigen::Matrix<double, 6, 1>> r(residuals);
  r.head<3>() = wp_ * (u - dp_);
  r.tail<3>() = wq_ * rq;
  if (jac == nullptr) return true;
  const Eigen::Matrix3d JrInv = so3::rightJacobianInverse(rq);
  using J64 = Eigen::Matrix<double, 6, 4, Eigen::RowMajor>;
  using J63 = Eigen::Matrix<double, 6, 3, Eigen::RowMajor>;
  if (jac[0] != nullptr) {
    Eigen::Map<J63> J(jac[0]);
    J.setZero();
    J.topRows<3>() = -wp_ * RbT;
  }
  if (jac[1] != nullptr) {
    Eigen::Map<J64> J(jac[1]);
    J.setZero();
    J.block<3, 3>(0, 0) = wp_ * so3::hat(u);
    J.block<3, 3>(3, 0) = -wq_ * JrInv * q_be.toRotationMatrix().transpose();
  }
  if (jac[2] != nullptr) {
    Eigen::Map<J63> J(jac[2]);
    J.setZero();
    J.topRows<3>() = wp_ * RbT;
  }
  if (jac[3] != nullptr) {
    Eigen::Map<J64> J(jac[3]);
    J.setZero();
    J.block<3, 3>(3, 0) = wq_ * JrInv;
  }
  return true;
}

}  // namespace liwo
