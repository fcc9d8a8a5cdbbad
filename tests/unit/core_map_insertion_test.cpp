// Which sweeps go into the map: only after the viewpoint moved or turned enough (map_insertion.hpp).
#include <gtest/gtest.h>

#include "liwo/core/map_insertion.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

Eigen::Isometry3d pose(const Eigen::Vector3d& p, const Eigen::Vector3d& rotvec) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3::exp(rotvec);
  T.translation() = p;
  return T;
}

TEST(MapInsertion, NeedsTranslationOrRotationSinceTheLastInsertedSweep) {
  const MapInsertionConfig cfg;  // 0.5 m, 0.1 rad
  const Eigen::Isometry3d last = pose({10, -3, 1}, {0.0, 0.0, 1.2});
  EXPECT_FALSE(viewpointChanged(last, last, cfg));  // at rest
  EXPECT_FALSE(viewpointChanged(last, last * pose({0.3, 0.2, 0.0}, {0.0, 0.0, 0.05}), cfg));
  EXPECT_TRUE(viewpointChanged(last, last * pose({0.45, 0.25, 0.0}, {0, 0, 0}), cfg));  // 0.51 m
  EXPECT_TRUE(viewpointChanged(last, last * pose({0, 0, 0}, {0.0, 0.08, 0.08}), cfg));  // 0.113 rad
  // The test is in the last inserted sweep's frame, so it does not depend on where the map's origin is.
  const Eigen::Isometry3d far = pose({1e4, 2e4, 5}, {0.3, -0.2, 2.5});
  EXPECT_FALSE(viewpointChanged(far, far * pose({0.3, 0.2, 0.0}, {0, 0, 0.05}), cfg));
  EXPECT_TRUE(viewpointChanged(far, far * pose({0.6, 0, 0}, {0, 0, 0}), cfg));
  // Zero thresholds: every sweep goes in (the behaviour before the gate).
  const MapInsertionConfig every{0.0, 0.0};
  EXPECT_TRUE(viewpointChanged(last, last, every));
}

}  // namespace
}  // namespace liwo
