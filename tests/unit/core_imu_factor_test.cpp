#include <gtest/gtest.h>

#include "core_inertial_test_util.hpp"
#include "liwo/core/imu_odometer_factor.hpp"
#include "liwo/core/manifold.hpp"

namespace liwo {
namespace {

constexpr int64_t kMs = 1'000'000;

struct Scenario {
  test::CircleMotion m;
  Eigen::Vector3d ba{0.08, -0.05, 0.1}, bg{0.004, -0.003, 0.002};
  int64_t t0 = 100 * kMs, t1 = 200 * kMs;  // one 10 Hz sweep
  std::vector<ImuSample> imu = m.imuSeries(0, 300 * kMs, 2'500'000, ba, bg);
  std::vector<WheelSample> wheel = m.wheelSeries(1 * kMs, 300 * kMs, 10 * kMs);
};

Eigen::VectorXd evaluate(const ImuOdometerFactor& f, StateBlocks& b, StateBlocks& e) {
  const double* params[10] = {b.p, b.q, b.v, b.ba, b.bg, e.p, e.q, e.v, e.ba, e.bg};
  Eigen::VectorXd r(f.num_residuals());
  EXPECT_TRUE(f.Evaluate(params, r.data(), nullptr));
  return r;
}

TEST(ImuOdometerFactor, SmallAtTruthWithAndWithoutEta) {
  Scenario s;
  const Preintegration pre(s.imu, s.wheel, s.t0, s.t1, s.ba, s.bg, s.m.T_imu_wheel);
  ASSERT_TRUE(pre.delta().has_eta);
  StateBlocks b = StateBlocks::fromState(s.m.state(s.t0, s.ba, s.bg));
  StateBlocks e = StateBlocks::fromState(s.m.state(s.t1, s.ba, s.bg));
  const ImuOdometerFactor with_eta(pre.delta(), s.m.g_w, s.m.t_ok(), true);
  const ImuOdometerFactor no_eta(pre.delta(), s.m.g_w, s.m.t_ok(), false);
  EXPECT_EQ(with_eta.num_residuals(), 18);
  EXPECT_EQ(no_eta.num_residuals(), 15);
  // Whitened: well below one sigma (only discretisation error remains).
  EXPECT_LT(evaluate(with_eta, b, e).norm(), 0.05);
  EXPECT_LT(evaluate(no_eta, b, e).norm(), 0.05);
  // A 5 cm error of the end position is many sigmas for both the alpha and the eta rows.
  e.p[1] += 0.05;
  const Eigen::VectorXd r = evaluate(with_eta, b, e);
  EXPECT_GT(r.norm(), 10.0);
}

TEST(ImuOdometerFactor, FirstOrderBiasCorrectionIsUsed) {
  Scenario s;
  // Integrated with zero biases; the true biases enter only through the Jacobians.
  const Preintegration pre(s.imu, s.wheel, s.t0, s.t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                           s.m.T_imu_wheel);
  const ImuOdometerFactor f(pre.delta(), s.m.g_w, s.m.t_ok(), true);
  StateBlocks b = StateBlocks::fromState(s.m.state(s.t0, s.ba, s.bg));
  StateBlocks e = StateBlocks::fromState(s.m.state(s.t1, s.ba, s.bg));
  const double corrected = evaluate(f, b, e).norm();
  StateBlocks b0 = StateBlocks::fromState(s.m.state(s.t0));
  StateBlocks e0 = StateBlocks::fromState(s.m.state(s.t1));
  const double uncorrected = evaluate(f, b0, e0).norm();  // truth poses, but biases claimed zero
  EXPECT_LT(corrected, 0.1);
  EXPECT_GT(uncorrected, 10.0 * corrected);
}

TEST(ImuOdometerFactor, AnalyticJacobiansMatchNumeric) {
  Scenario s;
  const Preintegration pre(s.imu, s.wheel, s.t0, s.t1, s.ba, s.bg, s.m.T_imu_wheel);
  for (bool use_eta : {true, false}) {
    const ImuOdometerFactor f(pre.delta(), s.m.g_w, s.m.t_ok(), use_eta);
    NavState xb = s.m.state(s.t0, s.ba, s.bg), xe = s.m.state(s.t1, s.ba, s.bg);
    // Away from the truth and from the linearisation point, so every term of every Jacobian is exercised.
    xb.p += Eigen::Vector3d(0.2, -0.1, 0.05);
    xb.q = xb.q * so3::expQ(Eigen::Vector3d(0.05, -0.08, 0.1));
    xb.v += Eigen::Vector3d(0.3, 0.1, -0.2);
    xb.ba += Eigen::Vector3d(0.02, -0.01, 0.03);
    xb.bg += Eigen::Vector3d(0.01, 0.02, -0.015);
    xe.p += Eigen::Vector3d(-0.1, 0.3, 0.02);
    xe.q = xe.q * so3::expQ(Eigen::Vector3d(-0.1, 0.04, 0.2));
    xe.v += Eigen::Vector3d(-0.2, 0.1, 0.1);
    xe.ba += Eigen::Vector3d(0.01, 0.01, -0.02);
    xe.bg += Eigen::Vector3d(-0.003, 0.001, 0.002);
    StateBlocks b = StateBlocks::fromState(xb), e = StateBlocks::fromState(xe);
    EXPECT_LT(test::jacobianError(f, {b.p, b.q, b.v, b.ba, b.bg, e.p, e.q, e.v, e.ba, e.bg}), 1e-6)
        << "use_eta=" << use_eta;
  }
}

TEST(ImuOdometerFactor, WithoutWheelDataFallsBackTo15Rows) {
  Scenario s;
  const Preintegration pre(s.imu, {}, s.t0, s.t1, s.ba, s.bg, s.m.T_imu_wheel);
  const ImuOdometerFactor f(pre.delta(), s.m.g_w, s.m.t_ok(), /*use_eta=*/true);
  EXPECT_FALSE(f.usesEta());
  EXPECT_EQ(f.num_residuals(), 15);
  EXPECT_TRUE(f.sqrtInformation().allFinite());
  StateBlocks b = StateBlocks::fromState(s.m.state(s.t0, s.ba, s.bg));
  StateBlocks e = StateBlocks::fromState(s.m.state(s.t1, s.ba, s.bg));
  EXPECT_LT(evaluate(f, b, e).norm(), 0.05);
}

}  // namespace
}  // namespace liwo
