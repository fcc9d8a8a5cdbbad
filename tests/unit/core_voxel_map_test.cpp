#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "liwo/core/voxel_map.hpp"

namespace liwo {
namespace {

TEST(VoxelMap, CapsPointsPerVoxelAndKeepsSpacing) {
  VoxelMapConfig cfg;
  cfg.max_points_per_voxel = 5;
  cfg.min_point_spacing_m = 0.1;
  VoxelMap map(cfg);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 9; ++i) pts.emplace_back(0.05 + 0.11 * i, 0.5, 0.5);  // all in voxel (0,0,0)
  map.addPoints(pts);
  EXPECT_EQ(map.numVoxels(), 1u);
  EXPECT_EQ(map.numPoints(), 5u);
  map.clear();
  map.addPoints({Eigen::Vector3d(0.5, 0.5, 0.5), Eigen::Vector3d(0.55, 0.5, 0.5), Eigen::Vector3d(0.7, 0.5, 0.5)});
  EXPECT_EQ(map.numPoints(), 2u);  // the second is within 0.1 m of the first
}

TEST(VoxelMap, NearestMatchesBruteForceWithinTheNeighbourhood) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-4.0, 4.0);
  VoxelMapConfig cfg;
  cfg.min_point_spacing_m = 0.0;
  cfg.max_points_per_voxel = 1000;
  VoxelMap map(cfg);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 3000; ++i) pts.emplace_back(u(rng), u(rng), u(rng));
  map.addPoints(pts);
  std::vector<Eigen::Vector3d> out;
  for (int q = 0; q < 50; ++q) {
    const Eigen::Vector3d query(u(rng) * 0.5, u(rng) * 0.5, u(rng) * 0.5);
    ASSERT_EQ(map.nearest(query, 20, &out), 20u);
    std::vector<double> d;
    for (const auto& p : pts) d.push_back((p - query).norm());
    std::sort(d.begin(), d.end());
    // With ~6 points per m^3 the 20 nearest lie well within one voxel, so brute force must agree exactly.
    for (std::size_t k = 0; k < 20; ++k) EXPECT_NEAR((out[k] - query).norm(), d[k], 1e-12);
  }
}

TEST(VoxelMap, SearchesOnlyTheAdjacentVoxelsAndNegativeCoordinates) {
  VoxelMap map;
  map.addPoints({Eigen::Vector3d(-0.5, -0.5, -0.5), Eigen::Vector3d(2.5, 0.5, 0.5)});
  std::vector<Eigen::Vector3d> out;
  EXPECT_EQ(map.nearest(Eigen::Vector3d(0.5, 0.5, 0.5), 20, &out), 1u);  // (2.5,..) is two voxels away
  EXPECT_TRUE(out[0].isApprox(Eigen::Vector3d(-0.5, -0.5, -0.5)));
  EXPECT_EQ(map.nearest(Eigen::Vector3d(50, 50, 50), 20, &out), 0u);
  EXPECT_EQ(map.nearest(Eigen::Vector3d(NAN, 0, 0), 20, &out), 0u);
}

TEST(VoxelMap, RemovesFarVoxels) {
  VoxelMapConfig cfg;
  cfg.max_distance_m = 10.0;
  VoxelMap map(cfg);
  map.addPoints({Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(20, 0, 0), Eigen::Vector3d(0, -30, 0)});
  map.addPoints({Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d(1e300, 0, 0), Eigen::Vector3d(0, -1e7, 0)});
  std::vector<Eigen::Vector3d> out;
  EXPECT_EQ(map.nearest(Eigen::Vector3d(0, 0, -1e200), 20, &out), 0u);
  EXPECT_EQ(map.numPoints(), 3u);
  map.removeFarVoxels(Eigen::Vector3d::Zero());
  EXPECT_EQ(map.numVoxels(), 1u);
  EXPECT_EQ(map.numPoints(), 1u);
}

}  // namespace
}  // namespace liwo
