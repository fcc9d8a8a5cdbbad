// The lidar-mode plausibility test of a sweep's solution against its constant-velocity prediction.
#include <gtest/gtest.h>

#include "liwo/core/so3.hpp"
#include "liwo/core/sweep_check.hpp"

namespace liwo {
namespace {

TEST(SweepCheck, FlagsEndPosesFarFromThePrediction) {
  const SweepCheckConfig cfg;  // 0.2 m, 0.1 rad
  Eigen::Isometry3d pred = Eigen::Isometry3d::Identity();
  pred.linear() = so3::exp(Eigen::Vector3d(0, 0, 0.7));
  pred.translation() = Eigen::Vector3d(5, 2, 0);
  Eigen::Isometry3d near = pred;
  near.translation() += Eigen::Vector3d(0.12, -0.1, 0.05);
  near.linear() = near.linear() * so3::exp(Eigen::Vector3d(0, 0.02, 0.05));
  const SweepCheck ok = checkAgainstPrediction(pred, near, cfg);
  EXPECT_TRUE(ok.plausible);
  EXPECT_NEAR(ok.translation_m, Eigen::Vector3d(0.12, -0.1, 0.05).norm(), 1e-12);
  EXPECT_NEAR(ok.rotation_rad, Eigen::Vector3d(0, 0.02, 0.05).norm(), 1e-9);

  Eigen::Isometry3d jumped = pred;
  jumped.translation() += Eigen::Vector3d(0.25, 0, 0);
  EXPECT_FALSE(checkAgainstPrediction(pred, jumped, cfg).plausible);
  Eigen::Isometry3d turned = pred;
  turned.linear() = turned.linear() * so3::exp(Eigen::Vector3d(0, 0, 0.15));
  EXPECT_FALSE(checkAgainstPrediction(pred, turned, cfg).plausible);

  SweepCheckConfig off = cfg;
  off.max_translation_m = 0.0;  // no check
  EXPECT_TRUE(checkAgainstPrediction(pred, jumped, off).plausible);
}

}  // namespace
}  // namespace liwo
