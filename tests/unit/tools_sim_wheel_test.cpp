// Wheel pulse counters decode back to the true wheel speeds within one tick of quantisation; radius errors
// and scripted slip show up as they should.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_wheel.hpp"

namespace liwo::sim {
namespace {

struct Decoded {
  std::vector<double> t, left_mps, right_mps, true_left, true_right;
};

// Runs the wheel model at 1 kHz, samples the counters at `rate_hz` with a small modulo (many rollovers) and
// decodes speeds over windows of `window` frames the way a receiver would (difference modulo the counter range).
Decoded decode(const SimConfig& cfg, double duration_s, int window, uint64_t modulo) {
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, duration_s);
  WheelSimulator w(cfg.wheel);
  const double circumference = std::numbers::pi * cfg.wheel.diameter_m;
  const int steps_per_frame = static_cast<int>(std::lround(1000.0 / cfg.wheel.rate_hz));
  std::vector<uint64_t> left, right;
  std::vector<double> sum_l(1, 0.0), sum_r(1, 0.0);  // running integral of true ground speed
  double il = 0, ir = 0;
  for (int k = 0; k <= static_cast<int>(duration_s * 1000); ++k) {
    w.advance(traj.sample(k * 1e-3));
    if (k > 0) {
      il += w.state().left_ground_mps * 1e-3;
      ir += w.state().right_ground_mps * 1e-3;
    }
    if (k % steps_per_frame == 0) {
      left.push_back(w.leftTicks(modulo));
      right.push_back(w.rightTicks(modulo));
      sum_l.push_back(il);
      sum_r.push_back(ir);
    }
  }
  Decoded d;
  const double dt = window / cfg.wheel.rate_hz;
  for (size_t i = window; i < left.size(); ++i) {
    auto delta = [&](const std::vector<uint64_t>& c) {
      uint64_t total = 0;  // sum of per-frame differences, each modulo the counter range
      for (size_t j = i - window + 1; j <= i; ++j) total += (c[j] + modulo - c[j - 1]) % modulo;
      return static_cast<double>(total);
    };
    d.t.push_back(i / cfg.wheel.rate_hz);
    d.left_mps.push_back(delta(left) / cfg.wheel.ticks_per_rev * circumference / dt);
    d.right_mps.push_back(delta(right) / cfg.wheel.ticks_per_rev * circumference / dt);
    d.true_left.push_back((sum_l[i + 1] - sum_l[i + 1 - window]) / dt);
    d.true_right.push_back((sum_r[i + 1] - sum_r[i + 1 - window]) / dt);
  }
  return d;
}

TEST(SimWheel, PulsesDecodeToTrueSpeedWithinQuantisation) {
  SimConfig cfg = loadScene("parking_lot");  // turns: left and right differ
  cfg.wheel.radius_error_left = cfg.wheel.radius_error_right = 0.0;
  const int window = 25;  // 0.5 s
  const Decoded d = decode(cfg, 80.0, window, 256);
  const double tick_mps =
      std::numbers::pi * cfg.wheel.diameter_m / cfg.wheel.ticks_per_rev / (window / cfg.wheel.rate_hz);
  double max_diff = 0, max_err = 0;
  for (size_t i = 0; i < d.t.size(); ++i) {
    EXPECT_LE(std::abs(d.left_mps[i] - d.true_left[i]), tick_mps + 1e-6) << d.t[i];
    EXPECT_LE(std::abs(d.right_mps[i] - d.true_right[i]), tick_mps + 1e-6) << d.t[i];
    max_diff = std::max(max_diff, std::abs(d.true_left[i] - d.true_right[i]));
    max_err = std::max(max_err, std::abs(d.left_mps[i] - d.true_left[i]));
  }
  EXPECT_GT(max_diff, 0.3);            // the U-turns make the wheels differ: v ± ω·track/2
  EXPECT_GT(max_err, 0.1 * tick_mps);  // and quantisation is really there
}

TEST(SimWheel, TurnGivesTrackWidthDifference) {
  const SimConfig cfg = loadScene("parking_lot");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 60.0);
  const WheelSimulator w(cfg.wheel);
  for (double t = 0; t < 60; t += 0.37) {
    const TrajectorySample s = traj.sample(t);
    double l, r;
    w.groundSpeeds(s, l, r);
    const double v = (s.R.transpose() * s.v).x();
    EXPECT_NEAR(0.5 * (l + r), v, 1e-9);
    EXPECT_NEAR(r - l, s.omega_body.z() * cfg.wheel.track_width_m, 1e-6);
  }
}

TEST(SimWheel, RadiusErrorAndSlipScaleTheDecodedSpeed) {
  SimConfig cfg = loadScene("slip");
  cfg.wheel.radius_error_left = 0.01;  // 1 % larger left wheel: fewer ticks per metre
  cfg.wheel.radius_error_right = 0.0;
  const Decoded d = decode(cfg, 45.0, 10, 1u << 16);
  bool saw_spin = false, saw_lock = false;
  for (size_t i = 0; i < d.t.size(); ++i) {
    const double t_mid = d.t[i] - 0.1;  // the 10-frame window ends at t
    const double tick_mps = std::numbers::pi * cfg.wheel.diameter_m / cfg.wheel.ticks_per_rev / 0.2;
    if (t_mid > 5.2 && t_mid < 6.8 && d.true_right[i] > 0.5) {  // both wheels spin 30 % faster
      EXPECT_NEAR(d.right_mps[i], 1.3 * d.true_right[i], tick_mps + 1e-6) << d.t[i];
      saw_spin = true;
    }
    if (d.t[i] > 17.2 && d.t[i] < 17.8) {  // locked: no ticks at all while the vehicle still moves
      EXPECT_EQ(d.left_mps[i], 0.0) << d.t[i];
      EXPECT_GT(d.true_left[i], 0.5) << d.t[i];
      saw_lock = true;
    }
    if (t_mid > 30 && t_mid < 39 && d.true_left[i] > 1.0) {  // no slip: left reads 1 % slow
      EXPECT_NEAR(d.left_mps[i], d.true_left[i] / 1.01, tick_mps + 1e-6) << d.t[i];
    }
  }
  EXPECT_TRUE(saw_spin);
  EXPECT_TRUE(saw_lock);
}

TEST(SimWheel, CounterRollsOver) {
  WheelSimConfig c;
  c.ticks_per_rev = 100;
  WheelSimulator w(c);
  TrajectorySample s;
  s.v = Eigen::Vector3d(std::numbers::pi * c.diameter_m * 10.005, 0, 0);  // 10.005 rev/s
  for (int k = 0; k <= 1000; ++k) {
    s.t_s = k * 1e-3;
    w.advance(s);
  }
  // 1000.5 ticks after 1 s: counter 1000, which reads 1000 mod 256 = 232 on an 8-bit counter.
  EXPECT_EQ(w.leftTicks(1u << 30), 1000u);
  EXPECT_EQ(w.leftTicks(256), 1000u % 256);
}

}  // namespace
}  // namespace liwo::sim
