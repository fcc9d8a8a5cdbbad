// Wheel slip detection (wheel_slip.hpp) on synthetic residuals: the chi-square is the whitened wheel-velocity
// residual, its statistics under pure noise match chi-square(3), and the hysteresis enters/leaves as configured.
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace liwo
