// NCLT parsers on small fixture files in the published formats, plus garbage and corrupt-binary errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "liwo/tools/line_parser.hpp"
#include "liwo/tools/nclt.hpp"
#include "test_data.hpp"

namespace liwo::nclt {
namespace {

const std::filesystem::path kDir = test::sourceDir() / "tests/fixtures/nclt";
constexpr int64_t kU0 = 1326030975726043;

template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const text::ParseError& e) {
    return e.what();
  }
  return "no error";
}

TEST(NcltMs25, Fixture) {
  const auto ms = readMs25(kDir / "sensors/ms25.csv");
  ASSERT_EQ(ms.size(), 4u);
  EXPECT_EQ(ms[0].utime_us, kU0);
  EXPECT_NEAR(ms[0].mag_gauss.z(), 0.412, 1e-12);
  EXPECT_NEAR(ms[2].acc_mps2.x(), 0.07, 1e-12);
  EXPECT_NEAR(ms[2].acc_mps2.z(), -9.79, 1e-12);  // z down: gravity reads negative at rest
  EXPECT_NEAR(ms[3].gyro_radps.z(), 0.033, 1e-12);
  const auto imu = toImuSamples(ms);
  ASSERT_EQ(imu.size(), 4u);
  EXPECT_EQ(imu[1].t_ns, (kU0 + 21000) * 1000);
  EXPECT_NEAR(imu[1].gyro_radps.y(), -0.002, 1e-12);
  EXPECT_NE(errorOf([] { parseMs25("1,0,0,0,0,0,0,0,0\n", "m.csv"); }).find("m.csv:1: expected 10"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              parseMs25("1,0,0,0,0,0,0,0,0,0\n2,0,0,0,0,0,0,oops,0,0\n", "m.csv");
            }).find("m.csv:2: column 8"),
            std::string::npos);
  EXPECT_NE(
      errorOf([] { parseMs25("5,0,0,0,0,0,0,0,0,0\n4,0,0,0,0,0,0,0,0,0\n", "m.csv"); }).find("m.csv:2: utime 4"),
      std::string::npos);
  EXPECT_NE(errorOf([] { parseMs25("-5,0,0,0,0,0,0,0,0,0\n", "m.csv"); }).find("not a utime"), std::string::npos);
}

TEST(NcltWheels, Fixture) {
  const auto w = readWheels(kDir / "sensors/wheels.csv");
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[2].t_ns, (kU0 + 54000) * 1000);
  EXPECT_DOUBLE_EQ(w[2].left_mps, 1.22);
  EXPECT_DOUBLE_EQ(w[2].right_mps, 1.27);
  EXPECT_DOUBLE_EQ(w[0].speedMps(), 1.225);
  EXPECT_NE(errorOf([] { parseWheels("1,2\n", "w.csv"); }).find("w.csv:1: expected 3"), std::string::npos);
  EXPECT_NE(errorOf([] { parseWheels("1,2,inf\n", "w.csv"); }).find("w.csv:1: column 3"), std::string::npos);
}

TEST(NcltGroundTruth, FixtureSkipsNanRowsAndBuildsRotations) {
  const GroundTruth gt = readGroundTruth(kDir / "ground_truth/groundtruth_2012-01-08.csv");
  EXPECT_EQ(gt.skipped_nan_rows, 1u);
  ASSERT_EQ(gt.poses.size(), 3u);
  EXPECT_EQ(gt.poses[1].utime_us, kU0 + 10000);
  EXPECT_NEAR((gt.poses[2].xyz_m - Eigen::Vector3d(0.2, -0.1, -0.004)).norm(), 0.0, 1e-12);
  // Heading only: the body x axis points along the heading from north (x) towards east (y).
  GroundTruthPose h;
  h.rph_rad = Eigen::Vector3d(0, 0, M_PI / 2);
  EXPECT_NEAR((h.rotation() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);
  // Z-Y-X order: roll is applied first, in the body frame.
  GroundTruthPose rp;
  rp.rph_rad = Eigen::Vector3d(0.3, 0.2, 0.1);
  const Eigen::Matrix3d expected =
      (Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  EXPECT_NEAR((rp.rotation().toRotationMatrix() - expected).norm(), 0.0, 1e-12);
  const eval::Trajectory t = toTrajectory(gt);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_NEAR(t[1].t_s - t[0].t_s, 0.01, 1e-6);
  EXPECT_NEAR(t[2].q.angularDistance(gt.poses[2].rotation()), 0.0, 1e-12);
  EXPECT_NE(errorOf([] { parseGroundTruth("1,0,0,0,0,0\n", "g.csv"); }).find("g.csv:1: expected 7"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseGroundTruth("1,0,0,0,0,0,0\n1,0,0,0,0,0,0\n", "g.csv"); }).find("g.csv:2:"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseGroundTruth("1,0,0,0,0,0,0\n2,0,0,0,x,0,0\n", "g.csv"); }).find("g.csv:2: column 5"),
            std::string::npos);
  EXPECT_EQ(parseGroundTruth("1,NaN,0,0,0,0,0\n2,0,-nan,0,0,0,0\n", "g.csv").skipped_nan_rows, 2u);
}

TEST(NcltVelodyne, HitsPacketsFromBufferAndStream) {
  const std::string bytes = text::readFile(kDir / "velodyne_data/velodyne_hits.bin");
  const auto pkts = parseVelodyneHits(bytes, "hits.bin");
  ASSERT_EQ(pkts.size(), 2u);
  EXPECT_EQ(pkts[0].utime_us, kU0 + 1000);
  EXPECT_EQ(pkts[1].byte_offset, 24u + 3 * 8);
  ASSERT_EQ(pkts[0].points.size(), 3u);
  const Point& p = pkts[0].points[0];
  EXPECT_NEAR(p.x, 1.0, 1e-5);
  EXPECT_NEAR(p.y, -2.5, 1e-5);
  EXPECT_NEAR(p.z, 0.005, 1e-5);
  EXPECT_FLOAT_EQ(p.intensity, 17.0f);
  EXPECT_EQ(p.ring, 0);
  EXPECT_EQ(p.t_ns, (kU0 + 1000) * 1000);
  EXPECT_EQ(pkts[0].points[1].ring, 31);
  EXPECT_NEAR(pkts[0].points[2].x, -99.0, 1e-5);
  EXPECT_NEAR(pkts[0].points[2].z, 55.0, 1e-5);
  EXPECT_FLOAT_EQ(pkts[1].points[1].intensity, 255.0f);

  VelodyneHitsReader reader(kDir / "velodyne_data/velodyne_hits.bin");
  VelodynePacket pkt;
  std::size_t n = 0;
  while (reader.next(pkt)) {
    ASSERT_LT(n, pkts.size());
    EXPECT_EQ(pkt.utime_us, pkts[n].utime_us);
    EXPECT_EQ(pkt.byte_offset, pkts[n].byte_offset);
    ASSERT_EQ(pkt.points.size(), pkts[n].points.size());
    EXPECT_FLOAT_EQ(pkt.points.back().y, pkts[n].points.back().y);
    ++n;
  }
  EXPECT_EQ(n, 2u);
  EXPECT_THROW(VelodyneHitsReader(kDir / "missing.bin"), text::ParseError);
}

TEST(NcltVelodyne, CorruptHitsAreErrorsWithByteOffsets) {
  const std::string good = text::readFile(kDir / "velodyne_data/velodyne_hits.bin");
  std::string bad_magic = good;
  bad_magic[48 + 2] = 0;  // second packet's magic
  EXPECT_NE(errorOf([&] { parseVelodyneHits(bad_magic, "h.bin"); }).find("h.bin: byte 48: bad packet magic"),
            std::string::npos);
  EXPECT_NE(
      errorOf([&] { parseVelodyneHits(good.substr(0, good.size() - 1), "h.bin"); }).find("byte 48: packet of 2"),
      std::string::npos);
  EXPECT_NE(errorOf([&] { parseVelodyneHits(good.substr(0, 10), "h.bin"); }).find("truncated packet header"),
            std::string::npos);
  std::string huge = good;
  const uint32_t count = 0xFFFFFFFFu;
  std::memcpy(huge.data() + 8, &count, 4);
  EXPECT_NE(errorOf([&] { parseVelodyneHits(huge, "h.bin"); }).find("claims 4294967295 hits"), std::string::npos);
  EXPECT_TRUE(parseVelodyneHits("", "h.bin").empty());

  const auto path = std::filesystem::temp_directory_path() / "liwo_nclt_truncated_hits.bin";
  { std::ofstream(path, std::ios::binary) << good.substr(0, good.size() - 3); }
  VelodyneHitsReader reader(path);
  VelodynePacket pkt;
  EXPECT_TRUE(reader.next(pkt));
  EXPECT_NE(errorOf([&] { reader.next(pkt); }).find("byte 48: packet of 2 hits is truncated"), std::string::npos);
}

TEST(NcltVelodyne, SyncFile) {
  const Sweep s = readVelodyneSync(kDir / "velodyne_sync/1326030975826043.bin");
  EXPECT_EQ(s.t_end_ns, (kU0 + 100000) * 1000);
  EXPECT_EQ(s.t_begin_ns, s.t_end_ns - 100'000'000);
  ASSERT_EQ(s.points.size(), 3u);
  EXPECT_NEAR(s.points[1].x, -4.0, 1e-5);
  EXPECT_NEAR(s.points[2].x, 7.5, 1e-5);
  EXPECT_EQ(s.points[2].ring, 5);
  EXPECT_NE(errorOf([] { parseVelodyneSync("1234567", "s.bin", 0); }).find("s.bin: size 7"), std::string::npos);
  EXPECT_NE(errorOf([] { readVelodyneSync(kDir / "sensors/ms25.csv"); }).find("<utime>.bin"), std::string::npos);
}

}  // namespace
}  // namespace liwo::nclt
