#include "liwo/core/imu_odometer_factor.hpp"

#include <array>

#include "liwo/core/noise.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

// Rows of the 18-state covariance that survive without eta: alpha, beta, theta, ba, bg.
Eigen::MatrixXd selectCovariance(const Matrix18d& P, bool use_eta) {
  if (use_eta) return P;
  std::array<int, 15> idx{};
  for (int i = 0; i < 9; ++i) idx[i] = i;
  for (int i = 0; i < 6; ++i) idx[9 + i] = pre::kBa + i;
  Eigen::MatrixXd out(15, 15);
  for (int i = 0; i < 15; ++i) {
    for (int j = 0; j < 15; ++j) out(i, j) = P(idx[i], idx[j]);
  }
  return out;
}

}  // namespace

ImuOdometerFactor::ImuOdometerFactor(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w,
                                     const Eigen::Vector3d& t_ok, bool use_eta)
    : delta_(delta), g_(gravity_w), t_ok_(t_ok), use_eta_(use_eta && delta.has_eta) {
  set_num_residuals(use_eta_ ? 18 : 15);
  *mutable_parameter_block_sizes() = {3, 4, 3, 3, 3, 3, 4, 3, 3, 3};
  sqrt_info_ = sqrtInformationDynamic(selectCovariance(delta_.covariance, use_eta_));
}

bool ImuOdometerFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  using Vec3 = Eigen::Map<const Eigen::Vector3d>;
  const Vec3 p_b(parameters[0]), v_b(parameters[2]), ba_b(parameters[3]), bg_b(parameters[4]);
  const Vec3 p_e(parameters[5]), v_e(parameters[7]), ba_e(parameters[8]), bg_e(parameters[9]);
  const Eigen::Quaterniond q_b = Eigen::Map<const Eigen::Quaterniond>(parameters[1]).normalized();
  const Eigen::Quaterniond q_e = Eigen::Map<const Eigen::Quaterniond>(parameters[6]).normalized();
  const double dt = delta_.dt_s;
  const Eigen::Matrix3d R_b = q_b.toRotationMatrix(), R_e = q_e.toRotationMatrix();
  const Eigen::Matrix3d R_bT = R_b.transpose();

  const Eigen::Vector3d dbg = bg_b - delta_.bg_lin;
  const Eigen::Vector3d phi = delta_.J_gamma_bg * dbg;
  const Eigen::Quaterniond gamma_c = delta_.correctedGamma(bg_b);
  const Eigen::Vector3d pa = R_bT * (p_e - p_b - v_b * dt - 0.5 * g_ * dt * dt);
  const Eigen::Vector3d pv = R_bT * (v_e - v_b - g_ * dt);
  const Eigen::Quaterniond E = gamma_c.conjugate() * q_b.conjugate() * q_e;
  const Eigen::Vector3d r_theta = so3::logQ(E);
  const Eigen::Vector3d pe = R_bT * (p_e - p_b + R_e * t_ok_);

  const int n = num_residuals();
  const int iA = 0, iB = 3, iT = 6, iE = 9, iBa = use_eta_ ? 12 : 9, iBg = iBa + 3;
  Eigen::VectorXd e(n);
  e.segment<3>(iA) = pa - delta_.correctedAlpha(ba_b, bg_b);
  e.segment<3>(iB) = pv - delta_.correctedBeta(ba_b, bg_b);
  e.segment<3>(iT) = r_theta;
  if (use_eta_) e.segment<3>(iE) = pe - t_ok_ - delta_.correctedEta(bg_b);
  e.segment<3>(iBa) = ba_e - ba_b;
  e.segment<3>(iBg) = bg_e - bg_b;
  Eigen::Map<Eigen::VectorXd>(residuals, n) = sqrt_info_ * e;
  if (jacobians == nullptr) return true;

  const Eigen::Matrix3d I3 = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d Jr_inv = so3::rightJacobianInverse(r_theta);
  Eigen::MatrixXd J(n, 3);
  auto write = [&](int k) {
    const int cols = parameter_block_sizes()[k];
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> out(jacobians[k], n, cols);
    out.setZero();
    out.leftCols<3>() = sqrt_info_ * J;
  };
  for (int k = 0; k < 10; ++k) {
    if (jacobians[k] == nullptr) continue;
    J.setZero();
    switch (k) {
      case 0:  // p_b
        J.block<3, 3>(iA, 0) = -R_bT;
        if (use_eta_) J.block<3, 3>(iE, 0) = -R_bT;
        break;
      case 1:  // q_b, right perturbation
        J.block<3, 3>(iA, 0) = so3::hat(pa);
        J.block<3, 3>(iB, 0) = so3::hat(pv);
        J.block<3, 3>(iT, 0) = -Jr_inv * R_e.transpose() * R_b;
        if (use_eta_) J.block<3, 3>(iE, 0) = so3::hat(pe);
        break;
      case 2:  // v_b
        J.block<3, 3>(iA, 0) = -R_bT * dt;
        J.block<3, 3>(iB, 0) = -R_bT;
        break;
      case 3:  // ba_b
        J.block<3, 3>(iA, 0) = -delta_.J_alpha_ba;
        J.block<3, 3>(iB, 0) = -delta_.J_beta_ba;
        J.block<3, 3>(iBa, 0) = -I3;
        break;
      case 4:  // bg_b: gamma~ = gamma Exp(J dbg) moves by Exp(Jr(phi) J d), seen from the right of E.
        J.block<3, 3>(iA, 0) = -delta_.J_alpha_bg;
        J.block<3, 3>(iB, 0) = -delta_.J_beta_bg;
        J.block<3, 3>(iT, 0) =
            -Jr_inv * E.toRotationMatrix().transpose() * so3::rightJacobian(phi) * delta_.J_gamma_bg;
        if (use_eta_) J.block<3, 3>(iE, 0) = -delta_.J_eta_bg;
        J.block<3, 3>(iBg, 0) = -I3;
        break;
      case 5:  // p_e
        J.block<3, 3>(iA, 0) = R_bT;
        if (use_eta_) J.block<3, 3>(iE, 0) = R_bT;
        break;
      case 6:  // q_e
        J.block<3, 3>(iT, 0) = Jr_inv;
        if (use_eta_) J.block<3, 3>(iE, 0) = -R_bT * R_e * so3::hat(t_ok_);
        break;
      case 7:  // v_e
        J.block<3, 3>(iB, 0) = R_bT;
        break;
      case 8:  // ba_e
        J.block<3, 3>(iBa, 0) = I3;
        break;
      case 9:  // bg_e
        J.block<3, 3>(iBg, 0) = I3;
        break;
    }
    write(k);
  }
  return true;
}

}  // namespace liwo
