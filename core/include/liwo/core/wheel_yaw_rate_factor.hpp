#pragma once
// Wheel yaw-rate observation (unused in the paper; liwo mode uses it): the rear-wheel speed difference gives the
// yaw rate about the wheel frame's z axis, which the gyro measures too:
//   r = ( e_z^T R_ok^T (gyro - bg) - (v_right - v_left) / track_width ) / sigma
// It observes the gyro bias (the yaw component in the wheel frame) only. Block: bg[3].
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "liwo/core/types.hpp"

namespace liwo {

class WheelYawRateFactor final : public ceres::SizedCostFunction<1, 3> {
 public:
  WheelYawRateFactor(const WheelSample& wheel, double track_width_m, const Eigen::Vector3d& gyro_radps,
                     const Eigen::Isometry3d& T_imu_wheel, double sigma_radps);
  // The same as constructing anew, without allocation (for objects reused across sweeps).
  void reset(const WheelSample& wheel, double track_width_m, const Eigen::Vector3d& gyro_radps,
             const Eigen::Isometry3d& T_imu_wheel, double sigma_radps);

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

  double wheelYawRateRadps() const { return yaw_rate_; }

 private:
  double yaw_rate_;
  Eigen::Vector3d gyro_;
  Eigen::Vector3d axis_;  // wheel z axis in the IMU frame, R_ok e_z
  double inv_sigma_;
};

}  // namespace liwo
