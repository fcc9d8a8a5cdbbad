#include "liwo/core/wheel_yaw_rate_factor.hpp"

namespace liwo {

WheelYawRateFactor::WheelYawRateFactor(const WheelSample& wheel, double track_width_m,
                                       const Eigen::Vector3d& gyro_radps, const Eigen::Isometry3d& T_imu_wheel,
                                       double sigma_radps) {
  reset(wheel, track_width_m, gyro_radps, T_imu_wheel, sigma_radps);
}

void WheelYawRateFactor::reset(const WheelSample& wheel, double track_width_m, const Eigen::Vector3d& gyro_radps,
                               const Eigen::Isometry3d& T_imu_wheel, double sigma_radps) {
  yaw_rate_ = (wheel.right_mps - wheel.left_mps) / track_width_m;
  gyro_ = gyro_radps;
  axis_ = T_imu_wheel.linear().col(2);
  inv_sigma_ = 1.0 / sigma_radps;
}

bool WheelYawRateFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> bg(parameters[0]);
  residuals[0] = inv_sigma_ * (axis_.dot(gyro_ - bg) - yaw_rate_);
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 1, 3, Eigen::RowMajor>> J(jacobians[0]);
    J = -inv_sigma_ * axis_.transpose();
  }
  return true;
}

}  // namespace liwo
