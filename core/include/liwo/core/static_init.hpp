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
#include <Eigen/Core>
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
};

enum class StaticInitStatus { kWaitingForStandstill, kCollecting, kDone };

struct StaticInitResult {
  NavState state;             // t, q (yaw 0), p = 0, v = 0, ba, bg
  Eigen::Vector3d gravity_w;  // (0, 0, -g)
  double acc_norm_std_mps2 = 0.0;
  double gyro_std_radps = 0.0;
  int imu_samples = 0;
  int wheel_samples = 0;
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
  void evaluate();

  StaticInitConfig config_;
  std::deque<ImuSample> imu_;
  std::deque<WheelSample> wheel_;
  StaticInitStatus status_ = StaticInitStatus::kWaitingForStandstill;
  std::string reason_ = "no IMU data yet";
  std::optional<StaticInitResult> result_;
  int rejected_ = 0;
};

}  // namespace liwo
