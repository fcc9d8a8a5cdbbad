#pragma once
// The estimator's input and output types, in the paper's terms. Times are integer nanoseconds of one sensor
// clock (t_ns); vectors are SI units. Frames: x forward, y left, z up (REP-103), as in the paper.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <vector>

namespace liwo {

// One IMU reading: gyroscope (rad/s) and specific force including gravity (m/s^2), in the IMU frame.
struct ImuSample {
  int64_t t_ns = 0;
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_mps2 = Eigen::Vector3d::Zero();
};

// Rear wheel speeds (m/s, forward positive), already converted from pulse counts upstream.
struct WheelSample {
  int64_t t_ns = 0;
  double left_mps = 0.0;
  double right_mps = 0.0;
  // Pulse counters: the speed step of one pulse over the sample's interval (larger wheel), m/s; a speed is a
  // whole number of steps, so its rounding error is uniform over one step per side. 0: a speed signal.
  double resolution_mps = 0.0;
  double speedMps() const { return 0.5 * (left_mps + right_mps); }
};

// One LiDAR return in the sensor frame, with its own firing time.
struct Point {
  float x = 0.f, y = 0.f, z = 0.f;
  float intensity = 0.f;
  int64_t t_ns = 0;
  uint16_t ring = 0;
  Eigen::Vector3d xyz() const { return {x, y, z}; }
};

// A sweep (a rotation, or a slice of one): points with per-point times within [t_begin_ns, t_end_ns].
struct Sweep {
  uint64_t seq = 0;
  int64_t t_begin_ns = 0;
  int64_t t_end_ns = 0;
  std::vector<Point> points;
};

// The paper's state x = [t, q, v, ba, bg] of the IMU frame in the world frame, at time t_ns.
struct NavState {
  int64_t t_ns = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();                 // position of the IMU in world (m)
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();      // rotation IMU -> world
  Eigen::Vector3d v = Eigen::Vector3d::Zero();                 // velocity in world (m/s)
  Eigen::Vector3d ba = Eigen::Vector3d::Zero();                // accelerometer bias (m/s^2)
  Eigen::Vector3d bg = Eigen::Vector3d::Zero();                // gyroscope bias (rad/s)
};

// CT-ICP style state of one sweep: the state at its begin and at its end.
struct SweepState {
  NavState begin;
  NavState end;
};

// Fixed transforms between sensors (calibrated offline). T_a_b maps points of frame b into frame a.
struct Extrinsics {
  Eigen::Isometry3d T_imu_lidar = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_imu_wheel = Eigen::Isometry3d::Identity();
  // The vehicle frame (REP-105 base_link) that outputs use; unset: the wheel frame (rear-axle centre on the
  // ground). Not used by the estimation itself.
  std::optional<Eigen::Isometry3d> T_imu_vehicle;
};

}  // namespace liwo
