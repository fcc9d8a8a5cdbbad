#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "core_inertial_test_util.hpp"
#include "liwo/core/consistency_factor.hpp"
#include "liwo/core/manifold.hpp"

namespace liwo {
namespace {

NavState someState() {
  NavState x;
  x.t_ns = 1'000'000'000;
  x.p = {1.0, -2.0, 0.5};
  x.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -0.4, 1.0).normalized()));
  x.v = {3.0, 0.2, -0.1};
  x.ba = {0.05, -0.02, 0.01};
  x.bg = {0.001, 0.002, -0.003};
  return x;
}

TEST(ConsistencyFactor, ZeroAtPreviousEndAndWhitenedBySigma) {
  const NavState prev = someState();
  const ConsistencyFactor f(prev, consistencyCovariance(0.1, 0.01, 0.2, 0.05, 0.001));
  EXPECT_LT(f.residual(StateBlocks::fromState(prev)).norm(), 1e-12);
  NavState moved = prev;
  moved.p.x() += 0.1;     // one sigma
  moved.bg.z() += 0.002;  // two sigmas
  const Vector15d r = f.residual(StateBlocks::fromState(moved));
  EXPECT_NEAR(r[0], 1.0, 1e-9);
  EXPECT_NEAR(r[14], 2.0, 1e-9);
  EXPECT_NEAR(r.norm(), std::sqrt(5.0), 1e-9);
}

TEST(ConsistencyFactor, RotationRowIsRightLogOfDifference) {
  const NavState prev = someState();
  const ConsistencyFactor f(prev, consistencyCovariance(1, 1, 1, 1, 1));
  NavState x = prev;
  const Eigen::Vector3d d(0.3, -0.2, 0.1);
  x.q = prev.q * so3::expQ(d);
  const Vector15d r = f.residual(StateBlocks::fromState(x));
  EXPECT_TRUE(r.segment<3>(3).isApprox(d, 1e-9)) << r.transpose();
}

TEST(ConsistencyFactor, AnalyticJacobianMatchesNumeric) {
  const NavState prev = someState();
  Matrix15d cov = consistencyCovariance(0.1, 0.02, 0.3, 0.05, 0.002);
  cov(0, 4) = cov(4, 0) = 0.0005;  // a correlated prior must also work
  const ConsistencyFactor f(prev, cov);
  NavState x = prev;
  x.p += Eigen::Vector3d(0.3, -0.1, 0.2);
  x.q = prev.q * so3::expQ(Eigen::Vector3d(0.4, 0.3, -0.5));
  x.v += Eigen::Vector3d(0.1, 0.2, 0.3);
  x.ba += Eigen::Vector3d(0.01, 0.02, 0.03);
  x.bg += Eigen::Vector3d(0.001, -0.002, 0.003);
  StateBlocks b = StateBlocks::fromState(x);
  EXPECT_LT(test::jacobianError(f, {b.p, b.q, b.v, b.ba, b.bg}), 1e-6);
}

TEST(ConsistencyFactor, AloneItPullsTheBeginStateBackToThePreviousEnd) {
  const NavState prev = someState();
  StateBlocks b = StateBlocks::fromState(prev);
  b.p[0] += 2.0;
  b.v[1] -= 1.0;
  const Eigen::Quaterniond q0 = Eigen::Map<Eigen::Quaterniond>(b.q) * so3::expQ(Eigen::Vector3d(0.3, 0.2, -0.4));
  Eigen::Map<Eigen::Quaterniond>(b.q) = q0;
  ceres::Problem problem;
  problem.AddResidualBlock(new ConsistencyFactor(prev, consistencyCovariance(0.1, 0.01, 0.1, 0.1, 0.01)), nullptr,
                           b.p, b.q, b.v, b.ba, b.bg);
  problem.SetManifold(b.q, new RightQuaternionManifold);
  ceres::Solver::Options opt;
  opt.max_num_iterations = 20;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  const NavState out = b.toState();
  EXPECT_LT((out.p - prev.p).norm(), 1e-8);
  EXPECT_LT((out.v - prev.v).norm(), 1e-8);
  EXPECT_LT(so3::logQ(prev.q.conjugate() * out.q).norm(), 1e-8);
}

TEST(StateMarginalCovariance, RecoversThePriorAndFillsAbsentBlocks) {
  const NavState prev = someState();
  Matrix15d prior = consistencyCovariance(0.1, 0.02, 0.3, 0.05, 0.002);
  prior(0, 4) = prior(4, 0) = 0.0005;
  StateBlocks b = StateBlocks::fromState(prev);
  ceres::Problem problem;
  problem.AddResidualBlock(new ConsistencyFactor(prev, prior), nullptr, b.p, b.q, b.v, b.ba, b.bg);
  problem.SetManifold(b.q, new RightQuaternionManifold);
  const Matrix15d fallback = consistencyCovariance(9, 9, 9, 9, 9);
  const std::optional<Matrix15d> m = stateMarginalCovariance(problem, b, fallback);
  ASSERT_TRUE(m.has_value());
  EXPECT_LT((*m - prior).cwiseAbs().maxCoeff(), 1e-9) << *m;

  // Only the pose in the problem: v, ba, bg come from the fallback.
  StateBlocks c = StateBlocks::fromState(prev);
  ceres::Problem pose_only;
  pose_only.AddResidualBlock(new ConsistencyFactor(prev, prior), nullptr, c.p, c.q, c.v, c.ba, c.bg);
  pose_only.SetManifold(c.q, new RightQuaternionManifold);
  pose_only.SetParameterBlockConstant(c.v);
  pose_only.SetParameterBlockConstant(c.ba);
  pose_only.SetParameterBlockConstant(c.bg);
  const std::optional<Matrix15d> n = stateMarginalCovariance(pose_only, c, fallback);
  ASSERT_TRUE(n.has_value());
  EXPECT_NEAR((*n)(6, 6), 81.0, 1e-12);
  EXPECT_NEAR((*n)(0, 0), prior(0, 0), 1e-9);
  EXPECT_EQ((*n)(0, 6), 0.0);
}

}  // namespace
}  // namespace liwo
