#pragma once
// The estimator's body is the IMU; users want a frame fixed to the vehicle (REP-105 base_link), or the IMU or
// the LiDAR itself. Every output (trajectory files, odometry, pose) goes through these functions, so that pose,
// twist and covariance are all expressed in the same chosen frame F, rigidly attached to the IMU by T_imu_F:
//   R_wF = R_wI R_IF,  p_wF = p_wI + R_wI t_IF,  v_wF = v_wI + R_wI (w_I x t_IF),  w_F = R_IF^T w_I.
// Covariance in the tangent order [p (m), theta (rad, right perturbation)] moves with the Jacobian
//   [[I, -R_wI [t_IF]x], [0, R_IF^T]].
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string_view>

#include "liwo/core/types.hpp"

namespace liwo {

enum class OutputFrame { kVehicle, kImu, kLidar };
std::string_view outputFrameName(OutputFrame f);                    // "vehicle", "imu", "lidar"
std::optional<OutputFrame> parseOutputFrame(std::string_view name);  // the names above
std::string_view rosFrameId(OutputFrame f);                         // "base_link", "imu_link", "lidar_link"

// T_imu_F of the chosen frame. The vehicle frame is extrinsics.T_imu_vehicle, else the wheel frame.
Eigen::Isometry3d imuToFrame(const Extrinsics& extrinsics, OutputFrame f);

struct FrameState {
  int64_t t_ns = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();             // origin of F in world
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // rotation F -> world
  Eigen::Vector3d v_world_mps = Eigen::Vector3d::Zero();  // velocity of F's origin in world
  Eigen::Vector3d v_body_mps = Eigen::Vector3d::Zero();   // the same in F (ROS twist.linear)
  Eigen::Vector3d w_body_radps = Eigen::Vector3d::Zero(); // angular rate in F (ROS twist.angular)
};

// x: IMU state; w_imu_radps: bias-corrected angular rate of the IMU, in the IMU frame.
FrameState toFrame(const NavState& x, const Eigen::Vector3d& w_imu_radps, const Eigen::Isometry3d& T_imu_F);
// The inverse for the pose only: the IMU pose whose frame F has pose T_w_F.
Eigen::Isometry3d imuPoseFromFrame(const Eigen::Isometry3d& T_w_F, const Eigen::Isometry3d& T_imu_F);
Eigen::Matrix<double, 6, 6> poseCovarianceInFrame(const Eigen::Matrix<double, 6, 6>& cov_imu,
                                                  const Eigen::Quaterniond& q_w_imu,
                                                  const Eigen::Isometry3d& T_imu_F);

}  // namespace liwo
