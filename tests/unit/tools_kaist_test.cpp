// KAIST Complex Urban parsers on small fixture files in the published formats, plus garbage-line errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "liwo/tools/kaist.hpp"
#include "liwo/tools/line_parser.hpp"
#include "test_data.hpp"

namespace liwo::kaist {
namespace {

const std::filesystem::path kDir = test::sourceDir() / "tests/fixtures/kaist";
constexpr int64_t kT0 = 1544582000000000000;

template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const text::ParseError& e) {
    return e.what();
  }
  return "no error";
}

TEST(KaistEncoder, FixtureAndWheelSpeeds) {
  const auto enc = readEncoder(kDir / "sensor_data/encoder.csv");
  ASSERT_EQ(enc.size(), 6u);
  EXPECT_EQ(enc[0].t_ns, kT0);
  EXPECT_EQ(enc[5].left_count, 2000);
  EXPECT_EQ(enc[5].right_count, 3010);
  const auto cal = readEncoderCalibration(kDir / "calibration/EncoderParameter.txt");
  EXPECT_DOUBLE_EQ(cal.resolution, 4096);
  EXPECT_DOUBLE_EQ(cal.left_diameter_m, 0.6235);
  EXPECT_DOUBLE_EQ(cal.right_diameter_m, 0.6229);
  EXPECT_DOUBLE_EQ(cal.wheel_base_m, 1.5245);
  const auto w = wheelSpeeds(enc, cal);
  ASSERT_EQ(w.size(), 5u);
  EXPECT_EQ(w[0].t_ns, kT0 + 5'000'000);  // middle of the first 10 ms interval
  EXPECT_NEAR(w[0].left_mps, M_PI * 0.6235 * 200 / 4096 / 0.01, 1e-12);
  EXPECT_NEAR(w[4].right_mps, M_PI * 0.6229 * 202 / 4096 / 0.01, 1e-12);
}

TEST(KaistEncoder, ErrorsNameFileAndLine) {
  EXPECT_NE(errorOf([] { parseEncoder("1,2,3\n2,3\n", "enc.csv"); }).find("enc.csv:2: expected 3 fields"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseEncoder("1,2,3\n2,3.5,4\n", "enc.csv"); }).find("enc.csv:2: column 2"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseEncoder("5,2,3\n\n4,3,4\n", "enc.csv"); }).find("enc.csv:3: stamp 4 is before"),
            std::string::npos);
  EXPECT_EQ(parseEncoder("5,2,3\n5,3,4\n", "enc.csv").size(), 2u);  // repeated stamps are allowed
  EXPECT_NE(errorOf([] { parseEncoder("-5,2,3\n", "enc.csv"); }).find("enc.csv:1: negative stamp"),
            std::string::npos);
  // Garbage counts at the int64 limits give (absurd) finite speeds, not an overflow.
  const auto extreme = wheelSpeeds(parseEncoder("0,-9223372036854775807,0\n10,9223372036854775807,0\n", "e.csv"),
                                   {4096, 0.6, 0.6, 1.5});
  ASSERT_EQ(extreme.size(), 1u);
  EXPECT_TRUE(std::isfinite(extreme[0].left_mps));
  EXPECT_EQ(wheelSpeeds(parseEncoder("5,2,3\n5,3,4\n", "enc.csv"), {4096, 0.6, 0.6, 1.5}).size(), 0u);
  EXPECT_NE(errorOf([] {
              parseEncoderCalibration("Encoder resolution: 4096\n", "p.txt");
            }).find("missing 'encoder left wheel diameter"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              parseEncoderCalibration(
                  "Encoder resolution: 4096\nEncoder left wheel diameter: -1\nEncoder right wheel diameter: 1\n"
                  "Encoder wheel base: 1\n",
                  "p.txt");
            }).find("p.txt:2:"),
            std::string::npos);
}

TEST(KaistImu, FixtureSeventeenAndEightColumns) {
  const auto xs = readXsensImu(kDir / "sensor_data/xsens_imu.csv");
  ASSERT_EQ(xs.size(), 4u);
  EXPECT_EQ(xs[0].t_ns, kT0 + 2'500'000);
  EXPECT_TRUE(xs[0].has_raw);
  EXPECT_NEAR(xs[1].q.z(), std::sin(0.005), 1e-6);
  EXPECT_NEAR(xs[1].q.norm(), 1.0, 1e-15);
  EXPECT_NEAR(xs[3].gyro_radps.z(), 0.103, 1e-12);
  EXPECT_NEAR(xs[3].acc_mps2.z(), 9.806, 1e-12);
  EXPECT_NEAR(xs[3].mag.x(), 0.31, 1e-12);
  const auto imu = toImuSamples(xs);
  ASSERT_EQ(imu.size(), 4u);
  EXPECT_EQ(imu[2].t_ns, xs[2].t_ns);
  EXPECT_NEAR(imu[2].acc_mps2.x(), 0.15, 1e-12);
  const auto old = parseXsensImu("100,0,0,0,1,0,0,0\n200,0,0,0,2,0,0,0.1\n", "old.csv");
  ASSERT_EQ(old.size(), 2u);
  EXPECT_FALSE(old[0].has_raw);
  EXPECT_DOUBLE_EQ(old[1].q.w(), 1.0);
  EXPECT_TRUE(toImuSamples(old).empty());
  EXPECT_NE(errorOf([] { parseXsensImu("100,0,0,0,1,0,0,0,1\n", "x.csv"); }).find("x.csv:1: expected 17"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseXsensImu("100,0,0,0,0,0,0,0\n", "x.csv"); }).find("zero norm"), std::string::npos);
  EXPECT_NE(errorOf([] { parseXsensImu("100,0,0,0,1,nan,0,0\n", "x.csv"); }).find("x.csv:1: column 6"),
            std::string::npos);
}

TEST(KaistDataStamp, Fixture) {
  const auto st = readDataStamp(kDir / "sensor_data/data_stamp.csv");
  ASSERT_EQ(st.size(), 8u);
  EXPECT_EQ(st[1].sensor, "imu");
  EXPECT_EQ(st[5].sensor, "velodyne_left");
  EXPECT_EQ(st[5].t_ns, st[4].t_ns);
  EXPECT_NE(errorOf([] { parseDataStamp("10,imu\n9,encoder\n", "d.csv"); }).find("d.csv:2:"), std::string::npos);
  EXPECT_NE(errorOf([] { parseDataStamp("10,imu,extra\n", "d.csv"); }).find("d.csv:1: expected 2"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseDataStamp("1e9,imu\n", "d.csv"); }).find("not an integer"), std::string::npos);
}

TEST(KaistCalibration, ExtrinsicsAreVehicleFromSensor) {
  const Eigen::Isometry3d T_v_imu = readExtrinsic(kDir / "calibration/Vehicle2IMU.txt");
  EXPECT_TRUE(T_v_imu.linear().isIdentity(1e-12));
  EXPECT_NEAR((T_v_imu.translation() - Eigen::Vector3d(-0.07, 0, 1.7)).norm(), 0.0, 1e-12);
  const Eigen::Isometry3d T_v_lidar = readExtrinsic(kDir / "calibration/Vehicle2LeftVLP.txt");
  // The sensor's x axis points to the vehicle's left (a quarter turn about z).
  EXPECT_NEAR((T_v_lidar.linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((T_v_lidar * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(-0.4, 1.45, 1.95)).norm(), 0.0, 1e-12);
  EXPECT_NE(errorOf([] { parseExtrinsic("T: 1 2 3\n", "v.txt"); }).find("missing 'R:"), std::string::npos);
  EXPECT_NE(errorOf([] { parseExtrinsic("R: 1 0 0 0 1 0 0 0 1\n", "v.txt"); }).find("missing 'T:"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseExtrinsic("# c\nR: 1 0 0 0 1 0 0 0\nT: 1 2 3\n", "v.txt"); }).find("v.txt:2:"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseExtrinsic("R: 2 0 0 0 1 0 0 0 1\nT: 1 2 3\n", "v.txt"); }).find("not a rotation"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseExtrinsic("R: -1 0 0 0 1 0 0 0 1\nT: 1 2 3\n", "v.txt"); }).find("not a rotation"),
            std::string::npos);  // a reflection
}

TEST(KaistGlobalPose, Fixture) {
  const auto gp = readGlobalPose(kDir / "global_pose.csv");
  ASSERT_EQ(gp.size(), 3u);
  EXPECT_EQ(gp[2].t_ns, kT0 + 20'000'000);
  EXPECT_NEAR((gp[1].T_world_vehicle.translation() - Eigen::Vector3d(332001.5, 4140000.75, 18.0)).norm(), 0.0,
              1e-6);
  EXPECT_NEAR(Eigen::AngleAxisd(gp[2].T_world_vehicle.linear()).angle(), 0.2, 1e-8);
  EXPECT_NEAR((gp[2].T_world_vehicle.linear() * Eigen::Vector3d::UnitX() -
               Eigen::Vector3d(std::cos(0.2), std::sin(0.2), 0))
                  .norm(),
              0.0, 1e-8);
  const eval::Trajectory traj = toTrajectory(gp);
  ASSERT_EQ(traj.size(), 3u);
  EXPECT_NEAR(traj[2].t_s - traj[0].t_s, 0.02, 1e-6);
  EXPECT_NEAR(traj[1].p.x(), 332001.5, 1e-6);
  EXPECT_NEAR(Eigen::AngleAxisd(traj[2].q).angle(), 0.2, 1e-8);
  EXPECT_NE(errorOf([] { parseGlobalPose("1,1,0,0,0,0,1,0,0,0,0,1\n", "g.csv"); }).find("g.csv:1: expected 13"),
            std::string::npos);
  EXPECT_NE(errorOf([] { parseGlobalPose("1,1,0,0,0,0,1,0,0,0,0,1,x\n", "g.csv"); }).find("g.csv:1: column 13"),
            std::string::npos);
}

// A VLP-16 scan as the dataset writes it: firings in order, 16 lasers each, beginning at any azimuth, turning in
// period_true (99.9..100.1 ms), stamped with its last point.
struct FiredScan {
  std::string bytes;
  std::vector<int64_t> t_true_ns;
  int64_t stamp_ns = 0;
};
FiredScan fireScan(double start_deg, double period_true_ms, bool ring_major = false) {
  constexpr int64_t kSeqNs = 55'296;
  const int firings = static_cast<int>(100e6 / kSeqNs);
  std::vector<std::array<float, 4>> pts;
  FiredScan out;
  for (int f = 0; f < firings; ++f)
    for (int l = 0; l < 16; ++l) {
      const int64_t t = static_cast<int64_t>(f) * kSeqNs + l * 2'304;
      const double cw = (start_deg + 360.0 * static_cast<double>(t) / (period_true_ms * 1e6)) * M_PI / 180.0;
      const double elev = (-15.0 + 2.0 * l) * M_PI / 180.0, r = 10.0 + 0.1 * l;
      pts.push_back({static_cast<float>(r * std::cos(elev) * std::cos(cw)),
                     static_cast<float>(-r * std::cos(elev) * std::sin(cw)), static_cast<float>(r * std::sin(elev)),
                     1.f});
      out.t_true_ns.push_back(t);
    }
  std::vector<std::size_t> order(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  if (ring_major)
    std::stable_sort(order.begin(), order.end(), [](std::size_t a, std::size_t b) { return a % 16 < b % 16; });
  std::vector<int64_t> t_sorted;
  for (std::size_t i : order) {
    out.bytes.append(reinterpret_cast<const char*>(pts[i].data()), sizeof(float) * 4);
    t_sorted.push_back(out.t_true_ns[i]);
  }
  out.t_true_ns = t_sorted;
  const int64_t last = *std::max_element(t_sorted.begin(), t_sorted.end());
  out.stamp_ns = kT0 + last;
  for (int64_t& t : out.t_true_ns) t += kT0;
  return out;
}

TEST(KaistVelodyne, FiringOrderScansAreTimedFromTheirOwnStartWhateverTheAzimuthAndPeriod) {
  for (const double start : {0.0, 12.9, 187.3, 359.6})
    for (const double period_ms : {99.9, 100.0, 100.1}) {
      const FiredScan scan = fireScan(start, period_ms);
      VelodyneBinInfo info;
      const Sweep s = parseVelodyneBin(scan.bytes, "scan.bin", scan.stamp_ns, {}, &info);
      ASSERT_EQ(s.points.size(), scan.t_true_ns.size());
      EXPECT_TRUE(info.firing_order) << start << " " << period_ms;
      EXPECT_NEAR(info.turn_deg, 360.0 * 100.0 / period_ms, 0.5);
      EXPECT_EQ(s.t_end_ns, scan.stamp_ns);
      double worst_ns = 0.0;
      for (std::size_t i = 0; i < s.points.size(); ++i)
        worst_ns = std::max(worst_ns, std::abs(static_cast<double>(s.points[i].t_ns - scan.t_true_ns[i])));
      // The nominal 100 ms turn against the true one: at most 0.1 % of a rotation, plus float azimuths.
      EXPECT_LT(worst_ns, 0.11e6) << start << " " << period_ms;
      EXPECT_LE(s.t_begin_ns, s.points.front().t_ns);
      EXPECT_GT(s.t_begin_ns, scan.stamp_ns - 100'200'000);
    }
}

TEST(KaistVelodyne, ScansNotInFiringOrderFallBackToTheAzimuthFromTheFirstPoint) {
  const FiredScan scan = fireScan(40.0, 100.0, /*ring_major=*/true);
  VelodyneBinInfo info;
  const Sweep s = parseVelodyneBin(scan.bytes, "rings.bin", scan.stamp_ns, {}, &info);
  EXPECT_FALSE(info.firing_order);
  EXPECT_GT(info.turn_deg, 390.0);  // sixteen turns, one per ring
  EXPECT_EQ(s.t_begin_ns, scan.stamp_ns - 100'000'000);
  // Ring 0 starts the file, so its first point is the reference: everything is about right except within 1 deg
  // of the start (jitter rule).
  std::size_t far = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i)
    if (std::abs(static_cast<double>(s.points[i].t_ns - scan.t_true_ns[i])) > 0.2e6) ++far;
  EXPECT_LT(far, s.points.size() / 200);
}

TEST(KaistVelodyne, PointsGetTimesFromAzimuthWithinTheSweep) {
  const Sweep s = readVelodyneBin(kDir / "sensor_data/VLP_left/1544582000020000000.bin");
  EXPECT_EQ(s.t_end_ns, kT0 + 20'000'000);
  EXPECT_EQ(s.t_begin_ns, kT0 + 20'000'000 - 100'000'000);
  ASSERT_EQ(s.points.size(), 6u);
  // Azimuths 0, -90, 180, +90, +0.5 (jitter before the start), -45 deg: clockwise fractions 0, 1/4, 1/2, 3/4, 0,
  // 1/8.
  const double expected_frac[6] = {0.0, 0.25, 0.5, 0.75, 0.0, 0.125};
  const uint16_t expected_ring[6] = {7, 0, 15, 8, 9, 6};
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(double(s.points[i].t_ns - s.t_begin_ns), expected_frac[i] * 1e8, 2e3) << i;  // float input
    EXPECT_EQ(s.points[i].ring, expected_ring[i]) << i;
    EXPECT_FLOAT_EQ(s.points[i].intensity, 5.0f + 2.0f * i);
    EXPECT_NEAR(s.points[i].xyz().norm(), 10.0, 1e-5);
  }
  VelodyneOptions fast;
  fast.period_ns = 50'000'000;  // 20 Hz
  const Sweep f = readVelodyneBin(kDir / "sensor_data/VLP_left/1544582000020000000.bin", fast);
  EXPECT_NEAR(double(f.points[2].t_ns - f.t_begin_ns), 25e6, 2e3);
}

TEST(KaistVelodyne, BadFilesAreErrors) {
  const std::string three_floats(12, '\0');
  EXPECT_NE(errorOf([&] { parseVelodyneBin(three_floats, "x.bin", 0); }).find("x.bin: size 12"),
            std::string::npos);
  EXPECT_TRUE(parseVelodyneBin("", "empty.bin", 5).points.empty());
  EXPECT_NE(errorOf([] { parseVelodyneBin("", "neg.bin", -1); }).find("negative stamp"), std::string::npos);
  float nan_point[8] = {NAN, 0, 0, 0, 1, 2, 3, 4};
  const Sweep s = parseVelodyneBin(std::string_view(reinterpret_cast<const char*>(nan_point), sizeof nan_point),
                                   "n.bin", 1'000'000'000);
  ASSERT_EQ(s.points.size(), 1u);  // the non-finite point is dropped
  EXPECT_FLOAT_EQ(s.points[0].x, 1.0f);
  EXPECT_NE(errorOf([] { readVelodyneBin(kDir / "calibration/Vehicle2IMU.txt"); }).find("<stamp_ns>.bin"),
            std::string::npos);
  EXPECT_NE(errorOf([] { readEncoder(kDir / "no_such_file.csv"); }).find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace liwo::kaist
