#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "liwo/core/preprocessing.hpp"

namespace liwo {
namespace {

Point pt(float x, float y, float z, int64_t t = 50) {
  Point p;
  p.x = x;
  p.y = y;
  p.z = z;
  p.t_ns = t;
  return p;
}

TEST(Preprocessing, DropsInvalidOutOfRangeAndOutOfTimePointsWithCounts) {
  Sweep s;
  s.t_begin_ns = 0;
  s.t_end_ns = 100;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  s.points = {pt(nan, 0, 0),    pt(0, inf, 0), pt(0.2f, 0, 0),       pt(500, 0, 0),
              pt(5, 0, 0, 200), pt(5, 0, 0),   pt(5.1f, 0.1f, 0.1f), pt(7, 0, 0)};
  PreprocessConfig cfg;
  PreprocessCounts c;
  const auto out = downsampleSweep(s, cfg, &c);
  EXPECT_EQ(c.input, 8u);
  EXPECT_EQ(c.invalid, 2u);
  EXPECT_EQ(c.out_of_range, 2u);
  EXPECT_EQ(c.out_of_time, 1u);
  EXPECT_EQ(c.kept, 2u);  // (5,0,0) and (5.1,..) share a 0.5 m voxel
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out[0].x, 5.f);
  EXPECT_FLOAT_EQ(out[1].x, 7.f);
}

TEST(Preprocessing, OnePointPerVoxelAndStride) {
  Sweep s;
  s.t_end_ns = 100;
  for (int i = 0; i < 1000; ++i) s.points.push_back(pt(2.0f + 0.01f * static_cast<float>(i), 0.25f, 0.25f));
  PreprocessConfig cfg;
  auto out = downsampleSweep(s, cfg, nullptr);
  EXPECT_EQ(out.size(), 20u);  // x spans [2, 12) in 0.5 m voxels
  cfg.point_stride = 100;
  out = downsampleSweep(s, cfg, nullptr);
  EXPECT_EQ(out.size(), 10u);
}

TEST(Preprocessing, GridSubsampleHonoursTheCap) {
  std::vector<Point> pts;
  for (int i = 0; i < 100; ++i) pts.push_back(pt(static_cast<float>(i) * 2.0f, 0, 0));
  EXPECT_EQ(gridSubsample(pts, 1.5, 0).size(), 100u);
  const auto capped = gridSubsample(pts, 1.5, 10);
  ASSERT_EQ(capped.size(), 10u);
  EXPECT_FLOAT_EQ(capped[1].x, 20.f);  // evenly spread, not the first ten
  EXPECT_EQ(gridSubsample(pts, 5.0, 0).size(), 40u);
  pts.push_back(pt(3e38f, 0, 0));  // finite but beyond any voxel index: dropped, never a UB cast
  EXPECT_EQ(gridSubsample(pts, 0.01, 0).size(), 100u);
}

}  // namespace
}  // namespace liwo
