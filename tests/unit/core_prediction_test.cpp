#include <gtest/gtest.h>

#include "core_inertial_test_util.hpp"
#include "liwo/core/prediction.hpp"

namespace liwo {
namespace {

constexpr int64_t kMs = 1'000'000;

struct Data {
  test::CircleMotion m;
  Eigen::Vector3d ba{0.05, 0.02, -0.04}, bg{0.002, 0.001, -0.003};
  std::vector<ImuSample> imu = m.imuSeries(0, 1000 * kMs, 5 * kMs, ba, bg);
  std::vector<WheelSample> wheel = m.wheelSeries(0, 1000 * kMs, 10 * kMs);
};

void expectClose(const NavState& a, const NavState& b, double tol_p, double tol_q, double tol_v) {
  EXPECT_EQ(a.t_ns, b.t_ns);
  EXPECT_LT((a.p - b.p).norm(), tol_p) << a.p.transpose() << " vs " << b.p.transpose();
  EXPECT_LT(so3::logQ(a.q.conjugate() * b.q).norm(), tol_q);
  EXPECT_LT((a.v - b.v).norm(), tol_v) << a.v.transpose() << " vs " << b.v.transpose();
}

TEST(Prediction, BeginIsPreviousEndAndEndMatchesTruthWithAndWithoutWheel) {
  Data d;
  const NavState prev = d.m.state(300 * kMs, d.ba, d.bg);
  const Preintegration pre(d.imu, d.wheel, 300 * kMs, 400 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                           d.m.T_imu_wheel);
  for (bool wheel : {true, false}) {
    const SweepState s = predictSweep(prev, pre, d.m.g_w, wheel);
    EXPECT_EQ(s.begin.t_ns, prev.t_ns);
    EXPECT_TRUE(s.begin.p.isApprox(prev.p));
    expectClose(s.end, d.m.state(400 * kMs, d.ba, d.bg), 1e-4, 1e-6, 1e-4);
    EXPECT_TRUE(s.end.bg.isApprox(prev.bg));  // biases carried over
  }
}

TEST(Prediction, WheelPredictionDoesNotInheritAVelocityError) {
  Data d;
  NavState prev = d.m.state(300 * kMs, d.ba, d.bg);
  prev.v += Eigen::Vector3d(1.0, -0.5, 0.0);
  const Preintegration pre(d.imu, d.wheel, 300 * kMs, 400 * kMs, d.ba, d.bg, d.m.T_imu_wheel);
  const NavState truth = d.m.state(400 * kMs, d.ba, d.bg);
  const NavState with = predictEnd(prev, pre, d.m.g_w, true);
  const NavState without = predictEnd(prev, pre, d.m.g_w, false);
  EXPECT_LT((with.p - truth.p).norm(), 1e-4);
  EXPECT_LT((with.v - truth.v).norm(), 1e-4);
  EXPECT_NEAR((without.p - truth.p).norm(), 0.1 * std::sqrt(1.25), 1e-3);  // |dv| * 0.1 s
}

TEST(Prediction, PredictPoseAtFollowsTheTrajectoryAtHighRate) {
  Data d;
  const NavState from = d.m.state(200 * kMs, d.ba, d.bg);
  for (int64_t t = 200 * kMs; t <= 700 * kMs; t += 37 * kMs) {
    const Eigen::Isometry3d T = predictPoseAt(from, d.imu, d.wheel, t, d.m.g_w, d.m.T_imu_wheel);
    const NavState truth = d.m.state(t);
    EXPECT_LT((T.translation() - truth.p).norm(), 5e-4) << t;
    EXPECT_LT(so3::log(truth.q.toRotationMatrix().transpose() * T.linear()).norm(), 1e-6);
    const NavState imu_only = predictStateAt(from, d.imu, d.wheel, t, d.m.g_w, d.m.T_imu_wheel, false);
    EXPECT_LT((imu_only.p - truth.p).norm(), 5e-4) << t;
  }
  // Asking for the past returns the start state unchanged.
  EXPECT_EQ(predictStateAt(from, d.imu, d.wheel, 100 * kMs, d.m.g_w, d.m.T_imu_wheel).t_ns, from.t_ns);
}

TEST(Prediction, WithoutImuFallsBackToConstantVelocity) {
  Data d;
  const NavState prev = d.m.state(300 * kMs);
  const Preintegration none({}, {}, 300 * kMs, 400 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                            d.m.T_imu_wheel);
  const NavState x = predictEnd(prev, none, d.m.g_w);
  EXPECT_EQ(x.t_ns, 400 * kMs);
  EXPECT_TRUE(x.p.isApprox(prev.p + 0.1 * prev.v));
  EXPECT_TRUE(x.q.isApprox(prev.q));
}

}  // namespace
}  // namespace liwo
