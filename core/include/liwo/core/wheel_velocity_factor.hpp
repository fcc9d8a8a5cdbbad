#pragma once
// Wheel velocity observation (paper eq. 12) of one state, written in the wheel frame k with the lever arm:
// the wheel-frame origin moves with v_k = R_ok^T (R^T v + w x t_ok), w = gyro - bg (IMU frame), and the
// encoder says v_k = [s, 0, 0] (forward speed; zero lateral and vertical = the non-holonomic constraint):
//   r = W ( R_ok^T (R^T v + (gyro - bg) x t_ok) - [s, 0, 0] ),   W = diag(1/sigma_fwd, 1/sigma_lat, 1/sigma_lat)
// The paper's v - R R_kl v^ drops the lever arm term and uses one sigma; with t_ok = 0 and equal sigmas the two
// have the same norm. sigma_lat <= 0 disables the non-holonomic rows (weight 0). Blocks: q[4], v[3], bg[3].
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace liwo {

class WheelVelocityFactor final : public ceres::SizedCostFunction<3, 4, 3, 3> {
 public:
  WheelVelocityFactor(double speed_mps, const Eigen::Vector3d& gyro_radps, const Eigen::Isometry3d& T_imu_wheel,
                      double sigma_forward_mps, double sigma_lateral_mps);
  // The same as constructing anew, without allocation (for objects reused across sweeps).
  void reset(double speed_mps, const Eigen::Vector3d& gyro_radps, const Eigen::Isometry3d& T_imu_wheel,
             double sigma_forward_mps, double sigma_lateral_mps);

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  double speed_mps_;
  Eigen::Vector3d gyro_;
  Eigen::Matrix3d R_ok_;
  Eigen::Vector3d t_ok_;
  Eigen::Matrix3d W_;
};

}  // namespace liwo
