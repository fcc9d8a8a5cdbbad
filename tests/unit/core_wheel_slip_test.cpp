// Wheel slip detection (wheel_slip.hpp) on synthetic residuals: the chi-square is the whitened wheel-velocity
// residual, its statistics under pure noise match chi-square(3), and the hysteresis enters/leaves as configured.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "liwo/core/so3.hpp"
#include "liwo/core/wheel_slip.hpp"

namespace liwo {
namespace {

// A state driving forward at speed_mps along its own x axis, yawed by `yaw` in world.
NavState driving(double speed_mps, double yaw) {
  NavState x;
  x.q = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  x.v = x.q * Eigen::Vector3d(speed_mps, 0, 0);
  x.bg = Eigen::Vector3d(0.001, -0.002, 0.003);
  return x;
}

WheelSample wheel(int64_t t_ns, double speed_mps) {
  return {t_ns, speed_mps, speed_mps};
}

TEST(CoreWheelSlip, ChiSquareIsTheWhitenedResidual) {
  const NavState x = driving(5.0, 0.7);
  const Eigen::Vector3d gyro = x.bg;  // no rotation: the lever arm adds nothing
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  EXPECT_NEAR(wheelVelocityChi2(x, wheel(0, 5.0), gyro, I, 0.05, 0.1), 0.0, 1e-18);
  EXPECT_NEAR(wheelVelocityChi2(x, wheel(0, 5.1), gyro, I, 0.05, 0.1), 4.0, 1e-9);  // (0.1 / 0.05)^2
  NavState sideways = x;
  sideways.v += x.q * Eigen::Vector3d(0, 0.2, 0);
  EXPECT_NEAR(wheelVelocityChi2(sideways, wheel(0, 5.0), gyro, I, 0.05, 0.1), 4.0, 1e-9);   // (0.2 / 0.1)^2
  EXPECT_NEAR(wheelVelocityChi2(sideways, wheel(0, 5.0), gyro, I, 0.05, 0.0), 0.0, 1e-18);  // no lateral rows
}

TEST(CoreWheelSlip, LeverArmOfATurningCarIsNoSlip) {
  // IMU 1.2 m ahead of the rear axle, turning at 0.5 rad/s: the axle moves slower sideways than the IMU.
  NavState x = driving(4.0, 0.0);
  Eigen::Isometry3d T_imu_wheel = Eigen::Isometry3d::Identity();
  T_imu_wheel.translation() = Eigen::Vector3d(-1.2, 0, 0);
  const Eigen::Vector3d w(0, 0, 0.5);
  const Eigen::Vector3d gyro = w + x.bg;
  // A rigid body: the axle's velocity is v_imu + w x t; make it purely forward at 4 m/s.
  x.v = Eigen::Vector3d(4.0, 0, 0) - w.cross(T_imu_wheel.translation());
  EXPECT_NEAR(wheelVelocityChi2(x, wheel(0, 4.0), gyro, T_imu_wheel, 0.05, 0.1), 0.0, 1e-12);
  EXPECT_GT(wheelVelocityChi2(x, wheel(0, 4.0), x.bg, T_imu_wheel, 0.05, 0.1), 30.0);  // ignoring the rotation
}

TEST(CoreWheelSlip, FalseAlarmRateUnderPureNoiseMatchesChiSquare3) {
  std::mt19937 rng(42);
  const double sf = 0.05, sl = 0.1;
  std::normal_distribution<double> nf(0.0, sf), nl(0.0, sl);
  const double chi2_3_p001 = 16.27;  // the chi-square(3) quantile at p = 0.001
  const int n = 20000;
  int above = 0;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    NavState x = driving(6.0, 0.1 * i);
    x.v += x.q * Eigen::Vector3d(nf(rng), nl(rng), nl(rng));
    const double c = wheelVelocityChi2(x, wheel(0, 6.0), x.bg, Eigen::Isometry3d::Identity(), sf, sl);
    sum += c;
    above += c > chi2_3_p001 ? 1 : 0;
  }
  EXPECT_NEAR(sum / n, 3.0, 0.1);                    // E[chi2(3)] = 3
  EXPECT_LT(static_cast<double>(above) / n, 0.003);  // p = 0.001 nominally
  // ... and a 10 % slip at 6 m/s (0.6 m/s, 12 sigma) is far above it.
  const NavState x = driving(6.0, 0.0);
  EXPECT_GT(wheelVelocityChi2(x, wheel(0, 6.6), x.bg, Eigen::Isometry3d::Identity(), sf, sl), 100.0);
  // The default entry threshold still takes a 30 % spin at 5 m/s (1.5 m/s) and rejects 0.5 m/s of quantisation.
  const WheelSlipConfig cfg;
  const NavState y = driving(5.0, 0.0);
  EXPECT_GT(wheelVelocityChi2(y, wheel(0, 6.5), y.bg, Eigen::Isometry3d::Identity(), sf, sl), cfg.enter_chi2);
  EXPECT_LT(wheelVelocityChi2(y, wheel(0, 5.5), y.bg, Eigen::Isometry3d::Identity(), sf, sl), cfg.enter_chi2);
}

TEST(CoreWheelSlip, HysteresisEntersFastAndLeavesAfterAgreeingSweeps) {
  WheelSlipConfig cfg;
  cfg.enter_chi2 = 16.0;
  cfg.exit_chi2 = 8.0;
  cfg.exit_sweeps = 3;
  WheelSlipState s;
  EXPECT_FALSE(updateWheelSlip(s, 12.0, cfg));  // between the thresholds: not entered
  EXPECT_TRUE(updateWheelSlip(s, 400.0, cfg));  // entered at once
  EXPECT_TRUE(updateWheelSlip(s, 2.0, cfg));    // 1 agreeing sweep
  EXPECT_TRUE(updateWheelSlip(s, 2.0, cfg));    // 2
  EXPECT_TRUE(updateWheelSlip(s, 12.0, cfg));   // above exit: the count restarts
  EXPECT_TRUE(updateWheelSlip(s, 2.0, cfg));
  EXPECT_TRUE(updateWheelSlip(s, 2.0, cfg));
  EXPECT_FALSE(updateWheelSlip(s, 2.0, cfg));  // 3 in a row: trusted again
  EXPECT_EQ(s.agreeing_sweeps, 0);
  EXPECT_FALSE(updateWheelSlip(s, 12.0, cfg));
}

TEST(CoreWheelSlip, TermsModeDropsTheWheelOnlyInLiwoWhileSlipping) {
  WheelSlipConfig cfg;
  WheelSlipState slipping;
  slipping.slipping = true;
  EXPECT_EQ(wheelTermsMode(Mode::kLiwo, slipping, cfg), Mode::kLio);
  EXPECT_EQ(wheelTermsMode(Mode::kLiwo, WheelSlipState{}, cfg), Mode::kLiwo);
  EXPECT_EQ(wheelTermsMode(Mode::kLio, slipping, cfg), Mode::kLio);
  EXPECT_EQ(wheelTermsMode(Mode::kLidar, slipping, cfg), Mode::kLidar);
  cfg.enabled = false;  // detection still runs, handling is off
  EXPECT_EQ(wheelTermsMode(Mode::kLiwo, slipping, cfg), Mode::kLiwo);
}

TEST(CoreWheelSlip, CheckUsesTheWheelSampleAtTheEndAndSkipsWithoutOne) {
  const InertialTermsConfig inertial;  // sigmas 0.05 / 0.1
  const WheelSlipConfig cfg;
  NavState x = driving(5.0, 0.3);
  x.t_ns = 1'000'000'000;
  WheelSlipState s;
  const std::vector<WheelSample> far = {wheel(5'000'000'000, 5.0), wheel(5'020'000'000, 5.0)};
  const WheelSlipCheck none = checkWheelSlip(s, x, far, x.bg, Eigen::Isometry3d::Identity(), inertial, cfg);
  EXPECT_FALSE(none.evaluated);
  EXPECT_FALSE(s.slipping);
  // Samples around t: interpolated to 5.0 + 1.5 = 6.5 m/s, i.e. the wheels spin 30 % fast.
  const std::vector<WheelSample> spin = {wheel(980'000'000, 6.0), wheel(1'020'000'000, 7.0)};
  const WheelSlipCheck c = checkWheelSlip(s, x, spin, x.bg, Eigen::Isometry3d::Identity(), inertial, cfg);
  EXPECT_TRUE(c.evaluated);
  EXPECT_NEAR(c.chi2, (1.5 / 0.05) * (1.5 / 0.05), 1e-6);
  EXPECT_TRUE(c.slipping);
  EXPECT_TRUE(s.slipping);
}

TEST(CoreWheelSlip, WheelYawIsTheIntegralOfTheSpeedDifference) {
  // 0.16 m/s faster on the right over a 1.6 m track: 0.1 rad/s, sampled at 50 Hz around [1.0, 1.1] s.
  std::vector<WheelSample> w;
  for (int k = 0; k <= 10; ++k) w.push_back({980'000'000 + k * 20'000'000, 4.0, 4.16});
  const auto yaw = wheelYawRad(w, 1'000'000'000, 1'100'000'000, 1.6, 200'000'000);
  ASSERT_TRUE(yaw.has_value());
  EXPECT_NEAR(*yaw, 0.01, 1e-12);
  // A ramp of the difference: the trapezoids are exact for a linear rate (0.1 -> 0.3 rad/s: mean 0.2).
  for (size_t k = 0; k < w.size(); ++k) {
    const double rate = 0.1 + 2.0 * (1e-9 * static_cast<double>(w[k].t_ns) - 1.0);  // rad/s
    w[k].right_mps = w[k].left_mps + 1.6 * rate;
  }
  EXPECT_NEAR(*wheelYawRad(w, 1'000'000'000, 1'100'000'000, 1.6, 200'000'000), 0.02, 1e-12);
  // Not covered, a hole inside, no track: nothing.
  EXPECT_FALSE(wheelYawRad(w, 1'000'000'000, 1'500'000'000, 1.6, 200'000'000).has_value());
  std::vector<WheelSample> holed = {w.front(), w.back()};
  holed.front().t_ns = 700'000'000;
  holed.back().t_ns = 1'400'000'000;
  EXPECT_FALSE(wheelYawRad(holed, 1'000'000'000, 1'100'000'000, 1.6, 200'000'000).has_value());
  EXPECT_FALSE(wheelYawRad(w, 1'000'000'000, 1'100'000'000, 0.0, 200'000'000).has_value());
}

// One wheel slipping 15 % at 4 m/s: the mean speed is off by 0.3 m/s (chi2 36, far below the speed test's enter
// threshold) but the wheels' yaw runs 0.0375 rad per 0.1 s sweep ahead of the gyro. The yaw window sees it in its
// second sweep; the same drive with the gyro agreeing never does; the slip ends after exit_sweeps agreeing sweeps.
TEST(CoreWheelSlip, YawTestCatchesOneWheelSlippingThatTheSpeedTestMisses) {
  InertialTermsConfig inertial;
  inertial.track_width_m = 1.6;
  const WheelSlipConfig cfg;  // sigma 0.013 rad, enter 50, exit 16, window 3
  const double v = 4.0, slip = 0.15;
  const auto run = [&](bool slipping_wheel, int sweeps, WheelSlipState& s, std::vector<WheelSlipCheck>* out) {
    for (int k = 0; k < sweeps; ++k) {
      const int64_t t0 = 1'000'000'000 + static_cast<int64_t>(k) * 100'000'000, t1 = t0 + 100'000'000;
      const double left = slipping_wheel ? v * (1.0 + slip) : v;
      std::vector<WheelSample> w;
      for (int i = -1; i <= 6; ++i) w.push_back({t0 + i * 20'000'000, left, v});
      NavState x = driving(v, 0.0);
      x.t_ns = t1;
      x.bg.setZero();
      SweepYaw yaw{t0, t1, 0.0, true};  // driving straight: the gyro sees no turn
      out->push_back(checkWheelSlip(s, x, w, x.bg, Eigen::Isometry3d::Identity(), inertial, cfg, yaw));
    }
  };
  std::vector<WheelSlipCheck> c;
  WheelSlipState s;
  run(false, 5, s, &c);
  for (const WheelSlipCheck& r : c) {
    EXPECT_TRUE(r.evaluated);
    EXPECT_NEAR(r.yaw_chi2, 0.0, 1e-12);
    EXPECT_FALSE(r.slipping);
  }
  c.clear();
  run(true, 3, s, &c);
  EXPECT_LT(c[0].chi2, cfg.enter_chi2);                      // the speed test alone would not enter
  EXPECT_NEAR(c[0].chi2, (0.3 / 0.05) * (0.3 / 0.05), 1.0);  // the mean speed is off by slip * v / 2
  const double per_sweep = slip * v / 1.6 * 0.1;             // rad
  EXPECT_NEAR(c[0].yaw_chi2, std::pow(per_sweep / 0.013, 2), 1e-6);
  EXPECT_FALSE(c[0].slipping);  // 8.3: one sweep is not yet evidence
  EXPECT_NEAR(c[1].yaw_chi2, std::pow(2 * per_sweep / 0.013, 2), 1e-6);
  EXPECT_FALSE(c[1].slipping);  // 33
  EXPECT_NEAR(c[2].yaw_chi2, std::pow(3 * per_sweep / 0.013, 2), 1e-6);
  EXPECT_TRUE(c[2].slipping);  // 75 > 50
  c.clear();
  run(false, 6, s, &c);  // the window forgets the slip sweep by sweep: below yaw_exit_chi2 from the second on
  EXPECT_NEAR(c[0].yaw_chi2, std::pow(2 * per_sweep / 0.013, 2), 1e-6);
  EXPECT_TRUE(c[0].slipping);   // 33: not agreeing
  EXPECT_TRUE(c[2].slipping);   // 8.3 and 0: 2 agreeing sweeps
  EXPECT_FALSE(c[3].slipping);  // 3 in a row
  EXPECT_FALSE(c[5].slipping);
  // Without the yaw test the same slip is never entered.
  WheelSlipConfig off = cfg;
  off.yaw_test = false;
  WheelSlipState s2;
  for (int k = 0; k < 5; ++k) {
    const int64_t t0 = 1'000'000'000 + k * 100'000'000;
    std::vector<WheelSample> w;
    for (int i = -1; i <= 6; ++i) w.push_back({t0 + i * 20'000'000, v * (1.0 + slip), v});
    NavState x = driving(v, 0.0);
    x.t_ns = t0 + 100'000'000;
    x.bg.setZero();
    const WheelSlipCheck r = checkWheelSlip(s2, x, w, x.bg, Eigen::Isometry3d::Identity(), inertial, off,
                                            SweepYaw{t0, t0 + 100'000'000, 0.0, true});
    EXPECT_EQ(r.yaw_chi2, 0.0);
    EXPECT_FALSE(r.slipping);
  }
}

}  // namespace
}  // namespace liwo
