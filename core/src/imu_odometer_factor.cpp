#include "liwo/core/imu_odometer_factor.hpp"

#include <array>

#include "liwo/core/noise.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

// Rows of the 18-state covariance that survive without eta: alpha, beta, theta, ba, bg.
Eigen::Matrix<double, 15, 15> selectCovariance15(const Matrix18d& P) {
  std::array<int, 15> idx{};
  for (int i = 0; i < 9; ++i) idx[i] = i;
  for (int i = 0; i < 6; ++i) idx[9 + i] = pre::kBa + i;
  Eigen::Matrix<double, 15, 15> out;
  for (int i = 0; i < 15; ++i) {
    for (int j = 0; j < 15; ++j) out(i, j) = P(idx[i], idx[j]);
  }
  return out;
}

}  // namespace

ImuOdometerFactor::ImuOdometerFactor(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w,
                                     const Eigen::Vector3d& t_ok, bool use_eta) {
  *mutable_parameter_block_sizes() = {3, 4, 3, 3, 3, 3, 4, 3, 3, 3};
  reset(delta, gravity_w, t_ok, use_eta);
}

ImuOdometerFactor::ImuOdometerFactor()
    : ImuOdometerFactor(PreintegratedDelta{}, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), false) {}

void ImuOdometerFactor::reset(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w,
                              const Eigen::Vector3d& t_ok, bool use_eta) {
  delta_ = delta;
  g_ = gravity_w;
  t_ok_ = t_ok;
  use_eta_ = use_eta && delta.has_eta;
  set_num_residuals(use_eta_ ? 18 : 15);
  sqrt_info_.setZero();
  if (use_eta_) {
    sqrt_info_ = liwo::sqrtInformation<18>(delta_.covariance);
  } else {
    sqrt_info_.topLeftCorner<15, 15>() = liwo::sqrtInformation<15>(selectCovariance15(delta_.covariance));
  }
}

// N = 18 (with eta) or 15 rows; fixed sizes so an evaluation never allocates.
template <int N>
bool ImuOdometerFactor::evaluateRows(double const* const* parameters, double* residuals,
                                     double** jacobians) const {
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

  using MatN = Eigen::Matrix<double, N, N>;
  const MatN S = sqrt_info_.template topLeftCorner<N, N>();
  const int iA = 0, iB = 3, iT = 6, iE = 9, iBa = use_eta_ ? 12 : 9, iBg = iBa + 3;
  Eigen::Matrix<double, N, 1> e;
  e.template segment<3>(iA) = pa - delta_.correctedAlpha(ba_b, bg_b);
  e.template segment<3>(iB) = pv - delta_.correctedBeta(ba_b, bg_b);
  e.template segment<3>(iT) = r_theta;
  if (use_eta_) e.template segment<3>(iE) = pe - t_ok_ - delta_.correctedEta(bg_b);
  e.template segment<3>(iBa) = ba_e - ba_b;
  e.template segment<3>(iBg) = bg_e - bg_b;
  Eigen::Map<Eigen::Matrix<double, N, 1>> r_out(residuals);
  r_out = S * e;
  if (jacobians == nullptr) return true;

  const Eigen::Matrix3d I3 = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d Jr_inv = so3::rightJacobianInverse(r_theta);
  Eigen::Matrix<double, N, 3> J;
  auto write = [&](int k) {
    if (k == 1 || k == 6) {  // quaternion blocks: 4 ambient columns, the 4th zero (manifold.hpp)
      Eigen::Map<Eigen::Matrix<double, N, 4, Eigen::RowMajor>> out(jacobians[k]);
      out.template leftCols<3>() = S * J;
      out.col(3).setZero();
    } else {
      Eigen::Map<Eigen::Matrix<double, N, 3, Eigen::RowMajor>> out(jacobians[k]);
      out = S * J;
    }
  };
  for (int k = 0; k < 10; ++k) {
    if (jacobians[k] == nullptr) continue;
    J.setZero();
    switch (k) {
      case 0:  // p_b
        J.template block<3, 3>(iA, 0) = -R_bT;
        if (use_eta_) J.template block<3, 3>(iE, 0) = -R_bT;
        break;
      case 1:  // q_b, right perturbation
        J.template block<3, 3>(iA, 0) = so3::hat(pa);
        J.template block<3, 3>(iB, 0) = so3::hat(pv);
        J.template block<3, 3>(iT, 0) = -Jr_inv * R_e.transpose() * R_b;
        if (use_eta_) J.template block<3, 3>(iE, 0) = so3::hat(pe);
        break;
      case 2:  // v_b
        J.template block<3, 3>(iA, 0) = -R_bT * dt;
        J.template block<3, 3>(iB, 0) = -R_bT;
        break;
      case 3:  // ba_b
        J.template block<3, 3>(iA, 0) = -delta_.J_alpha_ba;
        J.template block<3, 3>(iB, 0) = -delta_.J_beta_ba;
        J.template block<3, 3>(iBa, 0) = -I3;
        break;
      case 4:  // bg_b: gamma~ = gamma Exp(J dbg) moves by Exp(Jr(phi) J d), seen from the right of E.
        J.template block<3, 3>(iA, 0) = -delta_.J_alpha_bg;
        J.template block<3, 3>(iB, 0) = -delta_.J_beta_bg;
        J.template block<3, 3>(iT, 0) =
            -Jr_inv * E.toRotationMatrix().transpose() * so3::rightJacobian(phi) * delta_.J_gamma_bg;
        if (use_eta_) J.template block<3, 3>(iE, 0) = -delta_.J_eta_bg;
        J.template block<3, 3>(iBg, 0) = -I3;
        break;
      case 5:  // p_e
        J.template block<3, 3>(iA, 0) = R_bT;
        if (use_eta_) J.template block<3, 3>(iE, 0) = R_bT;
        break;
      case 6:  // q_e
        J.template block<3, 3>(iT, 0) = Jr_inv;
        if (use_eta_) J.template block<3, 3>(iE, 0) = -R_bT * R_e * so3::hat(t_ok_);
        break;
      case 7:  // v_e
        J.template block<3, 3>(iB, 0) = R_bT;
        break;
      case 8:  // ba_e
        J.template block<3, 3>(iBa, 0) = I3;
        break;
      case 9:  // bg_e
        J.template block<3, 3>(iBg, 0) = I3;
        break;
    }
    write(k);
  }
  return true;
}

bool ImuOdometerFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  return use_eta_ ? evaluateRows<18>(parameters, residuals, jacobians)
                  : evaluateRows<15>(parameters, residuals, jacobians);
}

}  // namespace liwo
