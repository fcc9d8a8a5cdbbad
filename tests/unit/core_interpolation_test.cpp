#include "liwo/core/interpolation.hpp"

#include <gtest/gtest.h>

namespace liwo {
namespace {

SweepState makeSweep() {
  SweepState s;
  s.begin.t_ns = 1'000'000'000;
  s.end.t_ns = 1'100'000'000;
  s.begin.p = {0, 0, 0};
  s.end.p = {1.0, 2.0, -0.5};
  s.end.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  s.begin.v = {1, 0, 0};
  s.end.v = {3, 0, 0};
  return s;
}

TEST(Interpolation, FractionClampsAndHandlesEmptySpan) {
  SweepState s = makeSweep();
  EXPECT_DOUBLE_EQ(sweepFraction(s, 1'050'000'000), 0.5);
  EXPECT_DOUBLE_EQ(sweepFraction(s, 0), 0.0);
  EXPECT_DOUBLE_EQ(sweepFraction(s, 2'000'000'000), 1.0);
  s.end.t_ns = s.begin.t_ns;
  EXPECT_DOUBLE_EQ(sweepFraction(s, 1'050'000'000), 0.0);
}

TEST(Interpolation, MidpointIsLerpAndSlerp) {
  const SweepState s = makeSweep();
  const Eigen::Isometry3d T = interpolatePose(s, 1'050'000'000);
  EXPECT_TRUE(T.translation().isApprox(Eigen::Vector3d(0.5, 1.0, -0.25), 1e-12));
  const Eigen::AngleAxisd aa(Eigen::Quaterniond(T.linear()));
  EXPECT_NEAR(aa.angle(), 0.2, 1e-12);
  EXPECT_NEAR(aa.axis().z(), 1.0, 1e-12);
  const NavState x = interpolateState(s, 1'025'000'000);
  EXPECT_NEAR(x.v.x(), 1.5, 1e-12);
  EXPECT_EQ(x.t_ns, 1'025'000'000);
}

TEST(Interpolation, EndpointsReproduceStates) {
  const SweepState s = makeSweep();
  EXPECT_TRUE(interpolatePose(s, s.begin.t_ns).isApprox(Eigen::Isometry3d::Identity(), 1e-12));
  const Eigen::Isometry3d Te = interpolatePose(s, s.end.t_ns);
  EXPECT_TRUE(Te.translation().isApprox(s.end.p, 1e-12));
  EXPECT_TRUE(Eigen::Quaterniond(Te.linear()).isApprox(s.end.q, 1e-12));
}

}  // namespace
}  // namespace liwo
