#pragma once
// Static initialisation for vehicles: wait for an uninterrupted standstill window (judged from the data, not from
// elapsed time), then estimate from its mean specific force a and mean angular rate w:
//   gyro bias  bg = w (at rest the true rate is zero; earth rate is below typical MEMS bias, ignored)
//   attitude   roll = atan2(a_y, a_z), pitch = atan2(-a_x, sqrt(a_y^2 + a_z^2)), yaw = 0 (unobservable)
//   gravity    g_w = (0, 0, -g), g = gravity_mps2 (nominal or local)
//   acc bias   ba = (|a| - g) a/|a|: only the along-gravity part. The horizontal part of ba cannot be told from
//              tilt at standstill; it ends up in the attitude (error ~ |ba_h| / g rad) and is left to the
//              estimator. With gravity_from_norm, g = |a| and ba = 0 instead.
//   velocity 0, position 0, time = last sample of the window.
// Standstill = over the last window_ns: std of |acc| and of each gyro axis below thresholds, | |acc| - g | and
// |mean gyro| bounded (rejects steady turns and steady acceleration), and every wheel speed ~ 0 if wheels report.
// Moving start (allow_moving, liwo: a restart while driving): the same steadiness of the IMU, but the wheels
// report a steady drive straight ahead (every speed >= min_moving_speed_mps, |mean gyro| small). The wheels give
// the velocity v_b = R_iw (v, 0, 0) and the acceleration a_b = R_iw (dv/dt, 0, 0) (difference of the window
// halves' mean speeds, robust to the encoder's quantisation), so the specific force minus a_b is "up":
//   u = mean acc - a_b, then roll, pitch and ba as above from u; bg = mean gyro (straight: true rate ~ 0);
//   velocity v_w = R v_b.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include "liwo/core/types.hpp"

namespace liwo {

struct StaticInitConfig {
  int64_t window_ns = 1'000'000'000;
  int min_imu_samples = 50;
  double max_acc_norm_std_mps2 = 0.05;
  double max_gyro_std_radps = 0.01;
  double max_acc_norm_error_mps2 = 0.5;  // | |mean acc| - g |
  double max_gyro_mean_radps = 0.1;      // larger is a turn, not a bias
  double max_wheel_speed_mps = 0.02;
  double gravity_mps2 = 9.80665;
  bool gravity_from_norm = false;
  // Moving start (the Estimator enables it in liwo mode and sets T_imu_wheel from its extrinsics).
  bool allow_moving = false;
  double min_moving_speed_mps = 1.0;
  double max_moving_acc_mps2 = 0.5;
  double max_moving_gyro_mean_radps = 0.01;
  Eigen::Isometry3d T_imu_wheel = Eigen::Isometry3d::Identity();
};

enum class StaticInitStatus { kWaitingForStandstill, kCollecting, kDone };

struct StaticInitResult {
  NavState state;             // t, q (yaw 0), p = 0, v = 0, ba, bg
  Eigen::Vector3d gravity_w;  // (0, 0, -g)
  double acc_norm_std_mps2 = 0.0;
  double gyro_std_radps = 0.0;
  int imu_samples = 0;
  int wheel_samples = 0;
  bool moving = false;  // a moving start (velocity from the wheels), not a standstill
};

class StaticInitializer {
 public:
  explicit StaticInitializer(const StaticInitConfig& config = {}) : config_(config) {}

  // Feed samples in time order; non-finite or non-increasing samples are dropped and counted. Once Done, further
  // samples are ignored and the result stays fixed.
  void addImu(const ImuSample& s);
  void addWheel(const WheelSample& s);

  StaticInitStatus status() const { return status_; }
  const std::string& reason() const { return reason_; }  // why not Done yet (human readable)
  const std::optional<StaticInitResult>& result() const { return result_; }
  int rejectedSamples() const { return rejected_; }

 private:
  struct Drive {
    double speed_mps = 0.0;  // forward speed at the window's end
    double acc_mps2 = 0.0;   // forward acceleration over the window
  };
  void evaluate();
  // A steady drive straight ahead over the IMU window, as the wheels and the gyro's mean rate report it.
  std::optional<Drive> steadyDrive(double gyro_mean_radps) const;

  StaticInitConfig config_;
  std::deque<ImuSample> imu_;
  std::deque<WheelSample> wheel_;
  StaticInitStatus status_ = StaticInitStatus::kWaitingForStandstill;
  std::string reason_ = "no IMU data yet";
  std::optional<StaticInitResult> result_;
  int rejected_ = 0;
};

}  // namespace liwo
