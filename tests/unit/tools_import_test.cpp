// liwo-import: points -> Velodyne packets -> decoder within the stated quantisation; the KAIST and NCLT fixtures
// -> recording -> RecordingReader gives back the same IMU, wheel and points, and the IMU-frame ground truth;
// the command line fails with the file (and line) on bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>

#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/tools/import.hpp"
#include "liwo/tools/kaist.hpp"
#include "liwo/tools/nclt.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;
using velodyne::Model;

constexpr double kDeg = std::numbers::pi / 180.0;
const fs::path kFixtures = fs::path(LIWO_SOURCE_DIR) / "tests" / "fixtures";
const fs::path kDbc = fs::path(LIWO_SOURCE_DIR) / "config" / "dbc" / "liwo_wheel.dbc";

double rangeOf(const Point& p) {
  return std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
}
double azimuthOf(const Point& p) {  // clockwise from x, degrees
  const double a = std::atan2(-static_cast<double>(p.y), static_cast<double>(p.x)) / kDeg;
  return a < 0 ? a + 360.0 : a;
}
double azimuthDiff(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return std::min(d, 360.0 - d);
}
double elevationOf(const Point& p) {
  return std::atan2(p.z, std::hypot(p.x, p.y)) / kDeg;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Points as a spinning sensor fires them: every laser of every firing sequence at its nominal elevation, the
// azimuth following the rotation, ranges varying smoothly.
std::vector<Point> firingGrid(Model m, double rpm, int64_t t0_ns, int sequences) {
  std::vector<Point> pts;
  const double deg_per_ns = rpm * 360.0 / 60.0 * 1e-9;
  for (int k = 0; k < sequences; ++k) {
    for (int l = 0; l < velodyne::lasersPerSequence(m); ++l) {
      const int64_t t = t0_ns + k * velodyne::sequencePeriodNs(m) + velodyne::laserFiringOffsetNs(m, l);
      const double az = 37.0 + deg_per_ns * static_cast<double>(t - t0_ns);
      const double el = velodyne::laserElevationDeg(m, l) * kDeg;
      const double r = 8.0 + 3.0 * std::sin(0.01 * k + l);
      Point p;
      p.x = static_cast<float>(r * std::cos(el) * std::cos(az * kDeg));
      p.y = static_cast<float>(-r * std::cos(el) * std::sin(az * kDeg));
      p.z = static_cast<float>(r * std::sin(el));
      p.intensity = static_cast<float>((k + l) % 256);
      p.t_ns = t;
      pts.push_back(p);
    }
  }
  return pts;
}

std::vector<Point> decodeAll(Model m, const std::vector<import::EncodedPacket>& packets) {
  velodyne::DecoderConfig cfg;
  cfg.model = m;
  velodyne::PacketDecoder dec(cfg);
  std::vector<Point> out;
  for (const auto& p : packets) EXPECT_TRUE(dec.decode(p.bytes, p.capture_t_ns, out).has_value());
  return out;
}

class PacketizerRoundTrip : public ::testing::TestWithParam<Model> {};

TEST_P(PacketizerRoundTrip, GridPointsComeBackWithinQuantisation) {
  const Model m = GetParam();
  const int64_t t0 = 1'544'582'000'000'123'456;  // not on a microsecond: the stamp rounding shows
  const std::vector<Point> in = firingGrid(m, 600.0, t0, 100);
  import::PointPacketizer pk(m, 600.0);
  std::vector<import::EncodedPacket> packets;
  const auto emit = [&](const import::EncodedPacket& p) { packets.push_back(p); };
  // Two batches, as two sweeps would come.
  const std::vector<Point> a(in.begin(), in.begin() + static_cast<std::ptrdiff_t>(in.size() / 2));
  const std::vector<Point> b(in.begin() + static_cast<std::ptrdiff_t>(in.size() / 2), in.end());
  pk.add(a, emit);
  pk.add(b, emit);
  pk.finish(emit);
  EXPECT_EQ(pk.stats().points_encoded, in.size());
  EXPECT_EQ(pk.stats().collisions + pk.stats().moved + pk.stats().late + pk.stats().out_of_range, 0u);
  for (std::size_t i = 1; i < packets.size(); ++i) EXPECT_GT(packets[i].capture_t_ns, packets[i - 1].capture_t_ns);

  const std::vector<Point> out = decodeAll(m, packets);
  ASSERT_EQ(out.size(), in.size());
  // Same order: firing sequence by firing sequence, lasers in firing order.
  const double res = velodyne::distanceResolutionM(m);
  for (std::size_t i = 0; i < in.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_LE(std::abs(rangeOf(out[i]) - rangeOf(in[i])), 0.5 * res + 1e-5);
    EXPECT_LE(azimuthDiff(azimuthOf(out[i]), azimuthOf(in[i])), 0.02);  // 0.01 deg packet counts + float
    EXPECT_NEAR(elevationOf(out[i]), elevationOf(in[i]), 1e-3);
    EXPECT_LE(std::abs(out[i].t_ns - in[i].t_ns), velodyne::sequencePeriodNs(m) / 2 + 500);
    EXPECT_EQ(out[i].intensity, in[i].intensity);
  }
}

INSTANTIATE_TEST_SUITE_P(Models, PacketizerRoundTrip, ::testing::Values(Model::VLP16, Model::HDL32E));

TEST(PacketizerTest, OffGridPointsKeepRangeAndAzimuthAndSnapElevation) {
  // Points between beams and between firings: range and azimuth survive, elevation goes to the nearest beam.
  std::vector<Point> in;
  for (int i = 0; i < 50; ++i) {
    const double az = 10.0 + 0.7 * i, el = -14.3 + 0.55 * i, r = 5.0 + 0.37 * i;
    Point p;
    p.x = static_cast<float>(r * std::cos(el * kDeg) * std::cos(az * kDeg));
    p.y = static_cast<float>(-r * std::cos(el * kDeg) * std::sin(az * kDeg));
    p.z = static_cast<float>(r * std::sin(el * kDeg));
    p.t_ns = 1'000'000'000 + static_cast<int64_t>(std::llround((az - 10.0) / 360.0 * 1e8));  // 600 rpm
    in.push_back(p);
  }
  import::PointPacketizer pk(Model::VLP16, 600.0);
  std::vector<import::EncodedPacket> packets;
  const auto emit = [&](const import::EncodedPacket& p) { packets.push_back(p); };
  pk.add(in, emit);
  pk.finish(emit);
  const std::vector<Point> out = decodeAll(Model::VLP16, packets);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_LE(std::abs(rangeOf(out[i]) - rangeOf(in[i])), 1e-3 + 1e-5);
    EXPECT_LE(azimuthDiff(azimuthOf(out[i]), azimuthOf(in[i])), 0.05);
    EXPECT_LE(std::abs(elevationOf(out[i]) - elevationOf(in[i])), 1.0 + 1e-3);  // VLP-16 beams 2 deg apart
    EXPECT_LE(std::abs(out[i].t_ns - in[i].t_ns), 30'000);
  }
}

TEST(PacketizerTest, SameLaserAndFiringMovesThenDrops) {
  Point p;
  p.x = 10.f;
  p.t_ns = 5'000'000'000;
  std::vector<Point> in = {p, p, p};  // three returns of one laser at one instant
  Point far = p;
  far.x = 500.f;  // beyond the 16-bit range field
  in.push_back(far);
  import::PointPacketizer pk(Model::VLP16, 600.0);
  std::vector<import::EncodedPacket> packets;
  const auto emit = [&](const import::EncodedPacket& e) { packets.push_back(e); };
  pk.add(in, emit);
  pk.finish(emit);
  EXPECT_EQ(pk.stats().points_in, 4u);
  EXPECT_EQ(pk.stats().points_encoded, 2u);
  EXPECT_EQ(pk.stats().moved, 1u);
  EXPECT_EQ(pk.stats().collisions, 1u);
  EXPECT_EQ(pk.stats().out_of_range, 1u);
  // An older sweep after a newer one was flushed is late, not silently misplaced.
  Point later = p;
  later.t_ns += 1'000'000'000;
  pk.add({later}, emit);
  pk.add({p}, emit);
  EXPECT_EQ(pk.stats().late, 1u);
}

class ImportFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("liwo_import_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ImportFixture, KaistFixtureToRecordingAndBack) {
  import::Dataset ds = import::openKaistDataset(kFixtures / "kaist");
  const std::vector<ImuSample> imu_in = ds.imu;
  const Sweep sweep_in = kaist::readVelodyneBin(kFixtures / "kaist/sensor_data/VLP_left/1544582000020000000.bin");
  const import::ImportStats st = import::writeRecording(ds, dir_ / "rec", kDbc, "test");
  EXPECT_EQ(st.sweeps, 1u);
  EXPECT_EQ(st.imu_datagrams, imu_in.size());
  EXPECT_EQ(st.wheel_frames, 6u);

  RecordingReader rec(dir_ / "rec");
  EXPECT_EQ(rec.manifest().lidar.model, "VLP16");
  EXPECT_EQ(rec.manifest().wheel.kind, "pulse");
  EXPECT_EQ(rec.manifest().wheel.ticks_per_rev, 4096);
  ASSERT_EQ(rec.imu().size(), imu_in.size());
  for (std::size_t i = 0; i < imu_in.size(); ++i) {
    EXPECT_EQ(rec.imu()[i].t_ns, imu_in[i].t_ns);
    EXPECT_LE((rec.imu()[i].gyro_radps - imu_in[i].gyro_radps).norm(), 1e-6);  // float on the wire
    EXPECT_LE((rec.imu()[i].acc_mps2 - imu_in[i].acc_mps2).norm(), 1e-5);
  }
  // 200 and 202 counts per 10 ms at 4096 counts per turn: the pulse decoder gives the same speeds.
  ASSERT_GE(rec.wheel().size(), 4u);
  for (const WheelSample& w : rec.wheel()) {
    EXPECT_NEAR(w.left_mps, std::numbers::pi * 0.6235 * 200 / 4096 / 0.01, 1e-6);
    EXPECT_NEAR(w.right_mps, std::numbers::pi * 0.6229 * 202 / 4096 / 0.01, 1e-6);
  }
  std::vector<Point> out;
  Sweep s;
  while (rec.nextSweep(s)) out.insert(out.end(), s.points.begin(), s.points.end());
  ASSERT_EQ(out.size(), sweep_in.points.size());
  for (const Point& in : sweep_in.points) {  // each input point has its decoded twin
    double best = 1e9;
    const Point* twin = nullptr;
    for (const Point& o : out) {
      const double d = std::abs(rangeOf(o) - rangeOf(in)) + 0.01 * azimuthDiff(azimuthOf(o), azimuthOf(in));
      if (d < best) best = d, twin = &o;
    }
    ASSERT_NE(twin, nullptr);
    EXPECT_LE(std::abs(rangeOf(*twin) - rangeOf(in)), 1e-3 + 1e-5);
    // The fixture's first point and its 0.5 deg "jitter" twin share a firing, which has one azimuth: their mean.
    const bool shares_firing = in.t_ns == sweep_in.points.front().t_ns;
    EXPECT_LE(azimuthDiff(azimuthOf(*twin), azimuthOf(in)), shares_firing ? 0.25 + 0.02 : 0.05);
    EXPECT_LE(std::abs(twin->t_ns - in.t_ns), 30'000);
  }

  // Ground truth: the vehicle pose as global_pose.csv has it (the vehicle frame), the first position at the
  // origin; moved into the IMU frame it is vehicle pose * Vehicle2IMU.
  ASSERT_EQ(rec.manifest().ground_truth, "ground_truth.tum");
  EXPECT_EQ(rec.manifest().ground_truth_frame, "vehicle");
  ASSERT_TRUE(rec.manifest().T_imu_vehicle);
  EXPECT_TRUE(rec.manifest().T_imu_vehicle->isApprox(rec.manifest().wheel.T_imu_wheel));
  const eval::Trajectory gt = eval::readTum(dir_ / "rec/ground_truth.tum");
  ASSERT_EQ(gt.size(), 3u);
  const Eigen::Matrix3d R2 = Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LE(gt[0].p.norm(), 1e-9);
  EXPECT_LE((gt[2].p - Eigen::Vector3d(2.0, 1.0, 0.0)).norm(), 1e-6);
  EXPECT_LE(gt[2].q.angularDistance(Eigen::Quaterniond(R2)), 1e-6);
  EXPECT_NEAR(gt[2].t_s, 1544582000.02, 1e-6);
  const eval::Trajectory gt_imu = recordingGroundTruth(dir_ / "rec", OutputFrame::kImu);
  ASSERT_EQ(gt_imu.size(), 3u);
  const Eigen::Vector3d lever(-0.07, 0.0, 1.7);
  EXPECT_LE((gt_imu[2].p - (Eigen::Vector3d(2.0, 1.0, 0.0) + R2 * lever - lever) - lever).norm(), 1e-6);
  // Extrinsics: LiDAR in the IMU frame = Vehicle2IMU^-1 * Vehicle2LeftVLP.
  EXPECT_LE((rec.manifest().lidar.T_imu_lidar.translation() - Eigen::Vector3d(-0.33, 0.45, 0.25)).norm(), 1e-9);
  EXPECT_LE((rec.manifest().wheel.T_imu_wheel.translation() - Eigen::Vector3d(0.07, 0.0, -1.7)).norm(), 1e-9);
}

TEST_F(ImportFixture, NcltFixtureToRecordingAndBack) {
  // The fixture folder has velodyne_data/velodyne_hits.bin (and velodyne_sync/, which hits take precedence over).
  import::Dataset ds = import::openNcltDataset(kFixtures / "nclt");
  const std::vector<nclt::VelodynePacket> hits =
      nclt::parseVelodyneHits(slurp(kFixtures / "nclt/velodyne_data/velodyne_hits.bin"), "hits");
  const import::ImportStats st = import::writeRecording(ds, dir_ / "rec", kDbc, "test");
  std::vector<Point> hit_points;
  for (const auto& pk : hits) hit_points.insert(hit_points.end(), pk.points.begin(), pk.points.end());
  std::size_t in_field = 0;  // the HDL-32E's 16-bit range field ends at 131 m
  for (const Point& p : hit_points) in_field += rangeOf(p) >= 0.002 && rangeOf(p) <= 131.0;
  EXPECT_GE(in_field, 2u);
  EXPECT_EQ(st.lidar.points_in, hit_points.size());
  EXPECT_EQ(st.lidar.out_of_range, hit_points.size() - in_field);

  RecordingReader rec(dir_ / "rec");
  EXPECT_EQ(rec.manifest().lidar.model, "HDL32E");
  EXPECT_EQ(rec.manifest().wheel.kind, "speed");
  // MS25 (x fwd, y right, z down) turned to REP-103: gravity reads +9.79 on z.
  ASSERT_EQ(rec.imu().size(), 4u);
  EXPECT_NEAR(rec.imu()[0].acc_mps2.z(), 9.79, 1e-5);
  EXPECT_NEAR(rec.imu()[0].acc_mps2.y(), 0.12, 1e-5);
  EXPECT_NEAR(rec.imu()[0].gyro_radps.z(), -0.03, 1e-6);
  EXPECT_EQ(rec.imu()[0].t_ns, 1'326'030'975'726'043'000);
  // Speeds through WHEEL_SPEEDS_BE (0.01 km/h steps): within half a step.
  ASSERT_EQ(rec.wheel().size(), 3u);
  const double step = 0.01 / 3.6;
  EXPECT_NEAR(rec.wheel()[0].left_mps, 1.20, step / 2 + 1e-9);
  EXPECT_NEAR(rec.wheel()[2].right_mps, 1.27, step / 2 + 1e-9);
  EXPECT_EQ(rec.wheel()[1].t_ns, 1'326'030'975'753'043'000);

  std::vector<Point> out;
  Sweep s;
  while (rec.nextSweep(s)) out.insert(out.end(), s.points.begin(), s.points.end());
  ASSERT_EQ(out.size(), in_field);
  std::size_t matched = 0;
  for (const Point& in : hit_points) {
    const double r = rangeOf(in);
    if (r < 0.002 || r > 131.0) continue;
    for (const Point& o : out)
      if (std::abs(rangeOf(o) - r) <= 1e-3 + 1e-5 && azimuthDiff(azimuthOf(o), azimuthOf(in)) <= 0.05) {
        ++matched;
        // Within the packet's time span (utime = its first firing) plus one firing.
        EXPECT_GE(o.t_ns, in.t_ns - 50'000);
        EXPECT_LE(o.t_ns, in.t_ns + 100'000'000);
        break;
      }
  }
  EXPECT_EQ(matched, in_field);

  // Ground truth: NaN row skipped; NED -> z up on both sides, first pose at the origin.
  const eval::Trajectory gt = eval::readTum(dir_ / "rec/ground_truth.tum");
  ASSERT_EQ(gt.size(), 3u);
  EXPECT_LE((gt[1].p - Eigen::Vector3d(0.1, 0.05, 0.002)).norm(), 1e-9);
  const nclt::GroundTruth raw = nclt::readGroundTruth(kFixtures / "nclt/ground_truth/groundtruth_2012-01-08.csv");
  const Eigen::Matrix3d F = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Matrix3d R = F * raw.poses[1].rotation().toRotationMatrix() * F;
  EXPECT_LE(gt[1].q.angularDistance(Eigen::Quaterniond(R)), 1e-6);
  // Heading 1.6 rad clockwise (NED) is -1.6 rad about z up.
  EXPECT_NEAR(Eigen::AngleAxisd(gt[1].q).angle() * Eigen::AngleAxisd(gt[1].q).axis().z(), -1.6, 0.05);
}

// ---- the command line ----
class ImportCli : public ImportFixture {
 protected:
  int run(const std::string& args) {
    const fs::path bin = fs::path(LIWO_BINARY_DIR) / "tools" / "liwo-import";
    if (!fs::exists(bin)) ADD_FAILURE() << bin << " not built (build the liwo-import target)";
    const std::string cmd =
        bin.string() + " " + args + " >" + (dir_ / "out").string() + " 2>" + (dir_ / "err").string();
    const int status = std::system(cmd.c_str());
    err_ = slurp(dir_ / "err");
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string err_;
};

TEST_F(ImportCli, WritesAReadableRecording) {
  ASSERT_EQ(run("--format kaist --input " + (kFixtures / "kaist").string() + " --out " + (dir_ / "rec").string() +
                " --dbc " + kDbc.string()),
            0)
      << err_;
  EXPECT_NE(slurp(dir_ / "out").find("1 sweeps"), std::string::npos) << slurp(dir_ / "out");
  EXPECT_TRUE(fs::exists(dir_ / "rec/liwo_wheel.dbc"));
  RecordingReader rec(dir_ / "rec");
  EXPECT_EQ(rec.imu().size(), 4u);
}

TEST_F(ImportCli, MissingFolderNamesIt) {
  EXPECT_EQ(run("--format nclt --input " + (dir_ / "nope").string() + " --out " + (dir_ / "rec").string()), 1);
  EXPECT_NE(err_.find((dir_ / "nope").string()), std::string::npos) << err_;
  EXPECT_FALSE(fs::exists(dir_ / "rec"));
}

TEST_F(ImportCli, MissingFileNamesIt) {
  fs::copy(kFixtures / "kaist", dir_ / "kaist", fs::copy_options::recursive);
  fs::remove(dir_ / "kaist/sensor_data/xsens_imu.csv");
  EXPECT_EQ(run("--format kaist --input " + (dir_ / "kaist").string() + " --out " + (dir_ / "rec").string()), 1);
  EXPECT_NE(err_.find("xsens_imu.csv: missing"), std::string::npos) << err_;
}

TEST_F(ImportCli, GarbageLineGivesFileAndLine) {
  fs::copy(kFixtures / "kaist", dir_ / "kaist", fs::copy_options::recursive);
  { std::ofstream(dir_ / "kaist/sensor_data/encoder.csv", std::ios::app) << "1544582000060000000,abc,3\n"; }
  EXPECT_EQ(run("--format kaist --input " + (dir_ / "kaist").string() + " --out " + (dir_ / "rec").string()), 1);
  EXPECT_NE(err_.find("encoder.csv:7:"), std::string::npos) << err_;

  fs::copy(kFixtures / "nclt", dir_ / "nclt", fs::copy_options::recursive);
  { std::ofstream(dir_ / "nclt/sensors/wheels.csv", std::ios::app) << "1326030975800043,1.2\n"; }
  EXPECT_EQ(run("--format nclt --input " + (dir_ / "nclt").string() + " --out " + (dir_ / "rec2").string()), 1);
  EXPECT_NE(err_.find("wheels.csv:4:"), std::string::npos) << err_;
}

TEST_F(ImportCli, KittiSaysWhyNot) {
  EXPECT_EQ(run("--format kitti --input " + dir_.string() + " --out " + (dir_ / "rec").string()), 2);
  EXPECT_NE(err_.find("no packet-level LiDAR model"), std::string::npos) << err_;
  EXPECT_NE(err_.find("liwo-run --format kitti"), std::string::npos) << err_;
}

}  // namespace
}  // namespace liwo
