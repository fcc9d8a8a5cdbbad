// Calibration tables and firing timing against the values printed in the Velodyne manuals.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <vector>

#include "liwo/drivers/velodyne_calibration.hpp"

namespace {

using namespace liwo::velodyne;
constexpr Model kModels[] = {Model::VLP16, Model::VLP32C, Model::HDL32E};

TEST(VelodyneCalibration, LaserCountsAndPacketLayout) {
  EXPECT_EQ(lasersPerSequence(Model::VLP16), 16);
  EXPECT_EQ(lasersPerSequence(Model::VLP32C), 32);
  EXPECT_EQ(lasersPerSequence(Model::HDL32E), 32);
  EXPECT_EQ(sequencesPerPacket(Model::VLP16), 24);
  EXPECT_EQ(sequencesPerPacket(Model::VLP32C), 12);
  EXPECT_EQ(sequencesPerPacket(Model::HDL32E), 12);
  for (Model m : kModels) EXPECT_EQ(lasersPerSequence(m) * sequencesPerPacket(m), kBlocksPerPacket * 32);
}

TEST(VelodyneCalibration, ElevationTablesFromManuals) {
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP16, 0), -15.0);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP16, 1), 1.0);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP16, 15), 15.0);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::HDL32E, 0), -30.67);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::HDL32E, 31), 10.67);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP32C, 0), -25.0);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP32C, 29), 15.0);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP32C, 3), -15.639);
  // Out-of-range lasers are harmless.
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP16, 16), 0.0);
  EXPECT_DOUBLE_EQ(laserElevationDeg(Model::VLP16, -1), 0.0);
  for (Model m : kModels) {
    std::set<double> unique;
    for (int l = 0; l < lasersPerSequence(m); ++l) unique.insert(laserElevationDeg(m, l));
    EXPECT_EQ(static_cast<int>(unique.size()), lasersPerSequence(m)) << modelName(m);
  }
  // VLP-16 spans -15..15 in 2 degree steps; HDL-32E -30.67..10.67 in 4/3 degree steps.
  std::vector<double> vlp16, hdl;
  for (int l = 0; l < 16; ++l) vlp16.push_back(laserElevationDeg(Model::VLP16, l));
  for (int l = 0; l < 32; ++l) hdl.push_back(laserElevationDeg(Model::HDL32E, l));
  std::sort(vlp16.begin(), vlp16.end());
  std::sort(hdl.begin(), hdl.end());
  for (size_t i = 1; i < vlp16.size(); ++i) EXPECT_NEAR(vlp16[i] - vlp16[i - 1], 2.0, 1e-9);
  for (size_t i = 1; i < hdl.size(); ++i) EXPECT_NEAR(hdl[i] - hdl[i - 1], 4.0 / 3.0, 0.011);
}

TEST(VelodyneCalibration, AzimuthOffsetsOnlyOnVlp32c) {
  int per_value[4] = {};
  for (int l = 0; l < 32; ++l) {
    EXPECT_EQ(laserAzimuthOffsetDeg(Model::HDL32E, l), 0.0);
    if (l < 16) {
      EXPECT_EQ(laserAzimuthOffsetDeg(Model::VLP16, l), 0.0);
    }
    const double d = laserAzimuthOffsetDeg(Model::VLP32C, l);
    if (d == 4.2)
      ++per_value[0];
    else if (d == 1.4)
      ++per_value[1];
    else if (d == -1.4)
      ++per_value[2];
    else if (d == -4.2)
      ++per_value[3];
    else
      ADD_FAILURE() << "laser " << l << " offset " << d;
  }
  // Four columns (manual table 9-6), symmetric about the block azimuth.
  EXPECT_EQ(per_value[0], per_value[3]);
  EXPECT_EQ(per_value[1], per_value[2]);
  EXPECT_EQ(laserAzimuthOffsetDeg(Model::VLP32C, 0), 1.4);    // -25 deg, column +1.4
  EXPECT_EQ(laserAzimuthOffsetDeg(Model::VLP32C, 1), -4.2);   // -1 deg
  EXPECT_EQ(laserAzimuthOffsetDeg(Model::VLP32C, 29), -1.4);  // 15 deg
  EXPECT_EQ(laserAzimuthOffsetDeg(Model::VLP32C, 6), 4.2);    // -0.667 deg
}

TEST(VelodyneCalibration, RingsOrderLasersByElevation) {
  for (Model m : kModels) {
    const int n = lasersPerSequence(m);
    std::vector<int> laser_of_ring(n, -1);
    for (int l = 0; l < n; ++l) {
      const int r = laserRing(m, l);
      ASSERT_GE(r, 0);
      ASSERT_LT(r, n);
      EXPECT_EQ(laser_of_ring[r], -1) << "ring used twice";
      laser_of_ring[r] = l;
    }
    for (int r = 1; r < n; ++r)
      EXPECT_LT(laserElevationDeg(m, laser_of_ring[r - 1]), laserElevationDeg(m, laser_of_ring[r]))
          << modelName(m);
  }
  EXPECT_EQ(laserRing(Model::VLP16, 0), 0);    // -15 deg
  EXPECT_EQ(laserRing(Model::VLP16, 15), 15);  // +15 deg
  EXPECT_EQ(laserRing(Model::VLP16, 1), 8);    // +1 deg
  EXPECT_EQ(laserRing(Model::VLP32C, 0), 0);
  EXPECT_EQ(laserRing(Model::VLP32C, 29), 31);
}

TEST(VelodyneCalibration, FiringTimingFromManuals) {
  EXPECT_EQ(sequencePeriodNs(Model::VLP16), 55296);
  EXPECT_EQ(sequencePeriodNs(Model::VLP32C), 55296);
  EXPECT_EQ(sequencePeriodNs(Model::HDL32E), 46080);
  EXPECT_EQ(firingOffsetNs(Model::VLP16, 0, 0), 0);
  EXPECT_EQ(firingOffsetNs(Model::VLP16, 0, 15), 15 * 2304);
  EXPECT_EQ(firingOffsetNs(Model::VLP16, 1, 0), 55296);  // second sequence of block 0
  EXPECT_EQ(firingOffsetNs(Model::VLP16, 23, 15), 23 * 55296 + 15 * 2304);
  EXPECT_EQ(firingOffsetNs(Model::HDL32E, 0, 31), 31 * 1152);
  EXPECT_EQ(firingOffsetNs(Model::HDL32E, 11, 1), 11 * 46080 + 1152);
  EXPECT_EQ(firingOffsetNs(Model::VLP32C, 0, 1), 0);  // lasers 0 and 1 fire together
  EXPECT_EQ(firingOffsetNs(Model::VLP32C, 0, 2), 2304);
  EXPECT_EQ(firingOffsetNs(Model::VLP32C, 0, 31), 15 * 2304);
  EXPECT_EQ(firingOffsetNs(Model::VLP32C, 3, 30), 3 * 55296 + 15 * 2304);
  // Every firing ends before the recharge: last firing + one firing slot <= sequence period.
  for (Model m : kModels)
    EXPECT_LT(firingOffsetNs(m, 0, lasersPerSequence(m) - 1), sequencePeriodNs(m)) << modelName(m);
  EXPECT_EQ(packetDurationNs(Model::VLP16, ReturnMode::Strongest), 24 * 55296);
  EXPECT_EQ(packetDurationNs(Model::VLP16, ReturnMode::Dual), 12 * 55296);
  EXPECT_EQ(packetDurationNs(Model::HDL32E, ReturnMode::Last), 12 * 46080);
  EXPECT_EQ(packetDurationNs(Model::VLP32C, ReturnMode::Dual), 6 * 55296);
}

TEST(VelodyneCalibration, FactoryBytesAndNames) {
  EXPECT_EQ(productId(Model::VLP16), 0x22);
  EXPECT_EQ(productId(Model::VLP32C), 0x28);
  EXPECT_EQ(productId(Model::HDL32E), 0x21);
  for (Model m : kModels) {
    EXPECT_EQ(modelFromProductId(productId(m)), m);
    EXPECT_EQ(modelFromName(modelName(m)), m);
  }
  EXPECT_FALSE(modelFromProductId(0x24).has_value());  // Puck Hi-Res: not supported
  EXPECT_EQ(modelFromName("vlp16"), Model::VLP16);
  EXPECT_FALSE(modelFromName("HDL-64E").has_value());
  EXPECT_EQ(returnModeByte(ReturnMode::Strongest), 0x37);
  EXPECT_EQ(returnModeByte(ReturnMode::Last), 0x38);
  EXPECT_EQ(returnModeByte(ReturnMode::Dual), 0x39);
  for (ReturnMode r : {ReturnMode::Strongest, ReturnMode::Last, ReturnMode::Dual})
    EXPECT_EQ(returnModeFromByte(returnModeByte(r)), r);
  EXPECT_FALSE(returnModeFromByte(0x3B).has_value());
  EXPECT_DOUBLE_EQ(distanceResolutionM(Model::VLP16), 0.002);
  EXPECT_DOUBLE_EQ(distanceResolutionM(Model::HDL32E), 0.002);
  EXPECT_DOUBLE_EQ(distanceResolutionM(Model::VLP32C), 0.004);
}

}  // namespace
