#include "liwo/core/consistency_factor.hpp"

#include "liwo/core/noise.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {

Matrix15d consistencyCovariance(double sigma_p_m, double sigma_q_rad, double sigma_v_mps, double sigma_ba_mps2,
                                double sigma_bg_radps) {
  Vector15d d;
  d << Eigen::Vector3d::Constant(sigma_p_m * sigma_p_m), Eigen::Vector3d::Constant(sigma_q_rad * sigma_q_rad),
      Eigen::Vector3d::Constant(sigma_v_mps * sigma_v_mps),
      Eigen::Vector3d::Constant(sigma_ba_mps2 * sigma_ba_mps2),
      Eigen::Vector3d::Constant(sigma_bg_radps * sigma_bg_radps);
  return d.asDiagonal();
}

ConsistencyFactor::ConsistencyFactor(const NavState& prev_end, const Matrix15d& covariance)
    : prev_(prev_end), sqrt_info_(sqrtInformation<15>(covariance)) {
  prev_.q.normalize();
}

bool ConsistencyFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> p(parameters[0]);
  const Eigen::Map<const Eigen::Quaterniond> q(parameters[1]);
  const Eigen::Map<const Eigen::Vector3d> v(parameters[2]);
  const Eigen::Map<const Eigen::Vector3d> ba(parameters[3]);
  const Eigen::Map<const Eigen::Vector3d> bg(parameters[4]);

  Vector15d e;
  const Eigen::Vector3d e_q = so3::logQ(prev_.q.conjugate() * q.normalized());
  e << p - prev_.p, e_q, v - prev_.v, ba - prev_.ba, bg - prev_.bg;
  Eigen::Map<Vector15d> r(residuals);
  r = sqrt_info_ * e;
  if (jacobians == nullptr) return true;

  // Raw Jacobian is identity per block except the rotation rows: d Log(q_prev^-1 q Exp(d)) / dd = Jr^-1(e_q).
  for (int k = 0; k < 5; ++k) {
    if (jacobians[k] == nullptr) continue;
    const int row0 = 3 * k;
    if (k == 1) {
      Eigen::Map<Eigen::Matrix<double, 15, 4, Eigen::RowMajor>> J(jacobians[k]);
      J.setZero();
      J.leftCols<3>() = sqrt_info_.middleCols<3>(row0) * so3::rightJacobianInverse(e_q);
    } else {
      Eigen::Map<Eigen::Matrix<double, 15, 3, Eigen::RowMajor>> J(jacobians[k]);
      J = sqrt_info_.middleCols<3>(row0);
    }
  }
  return true;
}

Vector15d ConsistencyFactor::residual(const StateBlocks& begin) const {
  Vector15d r;
  const double* params[5] = {begin.p, begin.q, begin.v, begin.ba, begin.bg};
  Evaluate(params, r.data(), nullptr);
  return r;
}

}  // namespace liwo
