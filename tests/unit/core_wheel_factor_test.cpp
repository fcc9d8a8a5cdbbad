#include <gtest/gtest.h>

#include "core_inertial_test_util.hpp"
#include "liwo/core/manifold.hpp"
#include "liwo/core/wheel_velocity_factor.hpp"
#include "liwo/core/wheel_yaw_rate_factor.hpp"

namespace liwo {
namespace {

constexpr int64_t kT = 700'000'000;

Eigen::Vector3d evalVel(const WheelVelocityFactor& f, StateBlocks& x) {
  const double* params[3] = {x.q, x.v, x.bg};
  Eigen::Vector3d r;
  EXPECT_TRUE(f.Evaluate(params, r.data(), nullptr));
  return r;
}

TEST(WheelVelocityFactor, ZeroAtTruthWithLeverArmAndGyroBias) {
  const test::CircleMotion m;
  const Eigen::Vector3d bg(0.01, -0.02, 0.015);
  StateBlocks x = StateBlocks::fromState(m.state(kT, Eigen::Vector3d::Zero(), bg));
  const ImuSample imu = m.imu(kT, Eigen::Vector3d::Zero(), bg);
  const WheelVelocityFactor f(m.wheel(kT).speedMps(), imu.gyro_radps, m.T_imu_wheel, 0.05, 0.1);
  EXPECT_LT(evalVel(f, x).norm(), 1e-12);
  // Dropping the lever arm (the paper's form) leaves an error of |w x t_ok| ~ 0.3 * 0.9 m/s.
  Eigen::Isometry3d no_arm = m.T_imu_wheel;
  no_arm.translation().setZero();
  const WheelVelocityFactor paper(m.wheel(kT).speedMps(), imu.gyro_radps, no_arm, 0.05, 0.1);
  EXPECT_GT(evalVel(paper, x).norm(), 1.0);
}

TEST(WheelVelocityFactor, NonHolonomicRowsPenaliseSideSlipUnlessDisabled) {
  const test::CircleMotion m;
  NavState s = m.state(kT);
  const Eigen::Matrix3d R_wk = s.q.toRotationMatrix() * m.R_ok();
  s.v += R_wk * Eigen::Vector3d(0, 0.2, 0);  // 0.2 m/s sideways in the wheel frame
  StateBlocks x = StateBlocks::fromState(s);
  const Eigen::Vector3d gyro = m.imu(kT).gyro_radps;
  const WheelVelocityFactor nh(m.speed_mps, gyro, m.T_imu_wheel, 0.05, 0.1);
  const Eigen::Vector3d r = evalVel(nh, x);
  EXPECT_NEAR(r[1], 2.0, 1e-9);  // 0.2 / 0.1
  EXPECT_NEAR(r[0], 0.0, 1e-9);
  const WheelVelocityFactor speed_only(m.speed_mps, gyro, m.T_imu_wheel, 0.05, 0.0);
  EXPECT_LT(evalVel(speed_only, x).norm(), 1e-9);
}

TEST(WheelVelocityFactor, AnalyticJacobianMatchesNumeric) {
  const test::CircleMotion m;
  NavState s = m.state(kT);
  s.v += Eigen::Vector3d(0.3, -0.2, 0.1);
  s.q = s.q * so3::expQ(Eigen::Vector3d(0.1, -0.05, 0.2));
  s.bg = Eigen::Vector3d(0.02, 0.01, -0.03);
  StateBlocks x = StateBlocks::fromState(s);
  const WheelVelocityFactor f(4.0, Eigen::Vector3d(0.1, -0.2, 0.5), m.T_imu_wheel, 0.05, 0.1);
  EXPECT_LT(test::jacobianError(f, {x.q, x.v, x.bg}), 1e-6);
}

TEST(WheelYawRateFactor, ObservesGyroBiasAboutWheelZ) {
  const test::CircleMotion m;
  const Eigen::Vector3d bg(0.0, 0.0, 0.0);
  const WheelSample w = m.wheel(kT);
  const ImuSample imu = m.imu(kT, Eigen::Vector3d::Zero(), bg);
  const WheelYawRateFactor f(w, m.track_m, imu.gyro_radps, m.T_imu_wheel, 0.02);
  EXPECT_NEAR(f.wheelYawRateRadps(), m.yaw_rate_radps, 1e-12);
  double r = 0.0;
  Eigen::Vector3d bg_est = Eigen::Vector3d::Zero();
  const double* p[1] = {bg_est.data()};
  ASSERT_TRUE(f.Evaluate(p, &r, nullptr));
  EXPECT_NEAR(r, 0.0, 1e-12);
  // A gyro with 0.01 rad/s bias about the wheel z axis: one bias-free estimate gives 0.5 sigma.
  const ImuSample biased = m.imu(kT, Eigen::Vector3d::Zero(), m.R_ok() * Eigen::Vector3d(0, 0, 0.01));
  const WheelYawRateFactor g(w, m.track_m, biased.gyro_radps, m.T_imu_wheel, 0.02);
  ASSERT_TRUE(g.Evaluate(p, &r, nullptr));
  EXPECT_NEAR(r, 0.5, 1e-9);
  bg_est = m.R_ok() * Eigen::Vector3d(0, 0, 0.01);
  ASSERT_TRUE(g.Evaluate(p, &r, nullptr));
  EXPECT_NEAR(r, 0.0, 1e-12);
  EXPECT_LT(test::jacobianError(g, {bg_est.data()}), 1e-6);
}

}  // namespace
}  // namespace liwo
