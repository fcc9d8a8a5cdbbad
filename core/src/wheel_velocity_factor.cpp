#include "liwo/core/wheel_velocity_factor.hpp"

#include "liwo/core/so3.hpp"

namespace liwo {

WheelVelocityFactor::WheelVelocityFactor(double speed_mps, const Eigen::Vector3d& gyro_radps,
                                         const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps,
                                         double sigma_lateral_mps) {
  reset(speed_mps, gyro_radps, T_imu_wheel, sigma_forward_mps, sigma_lateral_mps);
}

void WheelVelocityFactor::reset(double speed_mps, const Eigen::Vector3d& gyro_radps,
                                const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps,
                                double sigma_lateral_mps) {
  speed_mps_ = speed_mps;
  gyro_ = gyro_radps;
  R_ok_ = T_imu_wheel.linear();
  t_ok_ = T_imu_wheel.translation();
  const double w_lat = sigma_lateral_mps > 0.0 ? 1.0 / sigma_lateral_mps : 0.0;
  W_ = Eigen::Vector3d(1.0 / sigma_forward_mps, w_lat, w_lat).asDiagonal();
}

bool WheelVelocityFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Matrix3d R = Eigen::Map<const Eigen::Quaterniond>(parameters[0]).normalized().toRotationMatrix();
  const Eigen::Map<const Eigen::Vector3d> v(parameters[1]), bg(parameters[2]);
  const Eigen::Vector3d v_body = R.transpose() * v;
  const Eigen::Vector3d v_wheel = R_ok_.transpose() * (v_body + (gyro_ - bg).cross(t_ok_));
  Eigen::Map<Eigen::Vector3d> r(residuals);
  r = W_ * (v_wheel - Eigen::Vector3d(speed_mps_, 0, 0));
  if (jacobians == nullptr) return true;
  const Eigen::Matrix3d WRT = W_ * R_ok_.transpose();
  if (jacobians[0] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> J(jacobians[0]);
    J.setZero();
    J.leftCols<3>() = WRT * so3::hat(v_body);  // (R Exp(d))^T v = v_body + v_body x d
  }
  if (jacobians[1] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> J(jacobians[1]);
    J = WRT * R.transpose();
  }
  if (jacobians[2] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> J(jacobians[2]);
    J = WRT * so3::hat(t_ok_);  // -(d x t) = t x d
  }
  return true;
}

}  // namespace liwo
