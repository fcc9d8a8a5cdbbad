#pragma once
// Simulated rear-wheel encoders: each wheel's ground speed from the body motion at its contact point
// (v + ω × r), turned into wheel rotation with the wheel's true radius (nominal x (1 + radius error)) and the
// scripted slip, integrated to pulse counts (floor of revolutions x ticks_per_rev) that roll over.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "liwo/tools/sim_trajectory.hpp"

namespace liwo::sim {

// Wheel surface speed = ground speed x (1 + ratio) during [t_begin_s, t_end_s): > 0 spin, -1 locked wheel.
struct SlipEvent {
  double t_begin_s = 0.0;
  double t_end_s = 0.0;
  bool left = true;
  bool right = true;
  double ratio = 0.0;
};

struct WheelSimConfig {
  double rate_hz = 50.0;
  int ticks_per_rev = 96;
  double diameter_m = 0.65;        // nominal (what the manifest tells the estimator)
  double radius_error_left = 0.0;  // true radius = nominal x (1 + error)
  double radius_error_right = 0.0;
  double track_width_m = 1.6;
  Eigen::Isometry3d T_imu_wheel = Eigen::Isometry3d::Identity();  // rear-axle centre on the ground
  std::vector<SlipEvent> slips;
};

struct WheelState {
  double left_rev = 0.0, right_rev = 0.0;                // accumulated revolutions
  double left_ground_mps = 0.0, right_ground_mps = 0.0;  // true ground speed at each contact point
};

class WheelSimulator {
 public:
  explicit WheelSimulator(const WheelSimConfig& cfg) : cfg_(cfg) {}

  // Ground speed of the left/right rear contact points (forward component, m/s) at a trajectory sample.
  void groundSpeeds(const TrajectorySample& s, double& left_mps, double& right_mps) const;
  // Slip ratio applying to a wheel at time t.
  double slipRatio(double t_s, bool left) const;
  // Integrates the wheel rotation from the previous sample to s (trapezoid; call at >= 1 kHz).
  void advance(const TrajectorySample& s);

  const WheelState& state() const { return state_; }
  // Pulse counters: floor(revolutions x ticks_per_rev), wrapped into [0, modulo).
  uint64_t leftTicks(uint64_t modulo) const { return wrap(state_.left_rev, modulo); }
  uint64_t rightTicks(uint64_t modulo) const { return wrap(state_.right_rev, modulo); }
  const WheelSimConfig& config() const { return cfg_; }

 private:
  uint64_t wrap(double rev, uint64_t modulo) const;
  double revRate(double ground_mps, double t_s, bool left) const;

  WheelSimConfig cfg_;
  WheelState state_;
  bool started_ = false;
  double t_prev_ = 0.0, rate_l_prev_ = 0.0, rate_r_prev_ = 0.0;
};

}  // namespace liwo::sim
