#pragma once
// State prediction (paper eqs. 7-8): the begin state of the new sweep is the previous end state; the end state
// is the previous end propagated with the IMU-odometer increments (bias-corrected with the previous biases):
//   R_e = R_b gamma~,   v_e = v_b + g dt + R_b beta~,   p_e = p_b + v_b dt + g dt^2/2 + R_b alpha~
// With wheel data (eta valid) position and velocity come from the wheel instead, as in eq. 8's v term:
//   p_e = p_b + R_b (eta~ + t_ok) - R_e t_ok,   v_e = R_e (R_ok [s_e, 0, 0] - (gyro_e - bg) x t_ok)
// which does not inherit an error of v_b. Biases are carried over. Without IMU data: constant velocity.
#include <Eigen/Geometry>
#include <span>

#include "liwo/core/preintegration.hpp"
#include "liwo/core/types.hpp"

namespace liwo {

// The pose of a state's IMU in the world (rotation normalised).
Eigen::Isometry3d poseOf(const NavState& x);

// End state at preint.tEndNs() from prev_end (which must be at preint.tBeginNs()).
NavState predictEnd(const NavState& prev_end, const Preintegration& preint, const Eigen::Vector3d& gravity_w,
                    bool use_wheel = true);

// begin = prev_end (eq. 7), end = predictEnd (eq. 8).
SweepState predictSweep(const NavState& prev_end, const Preintegration& preint, const Eigen::Vector3d& gravity_w,
                        bool use_wheel = true);

// High-rate prediction from the last estimated state to t_ns (>= from.t_ns; earlier times return `from`),
// integrating the given samples without covariance.
NavState predictStateAt(const NavState& from, std::span<const ImuSample> imu, std::span<const WheelSample> wheel,
                        int64_t t_ns, const Eigen::Vector3d& gravity_w, const Eigen::Isometry3d& T_imu_wheel,
                        bool use_wheel = true);

// Pose of the IMU in world at t_ns (predictStateAt).
Eigen::Isometry3d predictPoseAt(const NavState& from, std::span<const ImuSample> imu,
                                std::span<const WheelSample> wheel, int64_t t_ns, const Eigen::Vector3d& gravity_w,
                                const Eigen::Isometry3d& T_imu_wheel, bool use_wheel = true);

// Lidar mode (no IMU): the sweep [t_begin_ns, t_end_ns] continues the motion from prev_end to last_end at constant
// velocity (T_rel^k on SE(3), approximated by scaling translation and angle). motion_* is the predicted begin->end
// motion in the begin frame, the mean of the motion prior.
struct ConstantVelocityPrediction {
  SweepState state;
  Eigen::Vector3d motion_p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond motion_q = Eigen::Quaterniond::Identity();
};
// Needs last_end.t_ns > prev_end.t_ns; velocities and biases are carried over from last_end.
ConstantVelocityPrediction predictConstantVelocity(const NavState& prev_end, const NavState& last_end,
                                                   int64_t t_begin_ns, int64_t t_end_ns);

}  // namespace liwo
