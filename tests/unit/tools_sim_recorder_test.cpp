// liwo-sim recordings end to end: the same seed gives the same bytes, and the project's own decoders read the
// files back into points on the scene's surfaces, IMU samples and wheel speeds that match the ground truth.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "liwo/core/so3.hpp"
#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/imu_datagram.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/velodyne_position.hpp"
#include "liwo/drivers/wheel_decoder.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"
#include "liwo/tools/trajectory.hpp"
#include "test_data.hpp"
#include "tools_sim_test_util.hpp"

namespace liwo::sim {
namespace {

namespace fs = std::filesystem;

// Removes this process's recordings when the tests end (they are tens of MB).
struct RemoveRecordings : ::testing::Environment {
  void TearDown() override {
    const std::string prefix = "liwo_sim_test_" + std::to_string(::getpid()) + "_";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(fs::temp_directory_path(), ec))
      if (e.path().filename().string().rfind(prefix, 0) == 0) fs::remove_all(e.path(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const kRemoveRecordings =
    ::testing::AddGlobalTestEnvironment(new RemoveRecordings);

fs::path dbcPath() {
  return test::sourceDir() / "config/dbc/liwo_wheel.dbc";
}

fs::path simulate(const std::string& scene, uint64_t seed, double duration, const std::string& tag, bool noise,
                  bool lidar = true) {
  // Per process: ctest may run the cases of this binary (and of other build trees) in parallel.
  const fs::path dir = fs::temp_directory_path() / ("liwo_sim_test_" + std::to_string(::getpid()) + "_" + tag);
  fs::remove_all(dir);
  SimOptions o;
  o.seed = seed;
  o.duration_s = duration;
  o.out_dir = dir;
  o.dbc_path = dbcPath();
  o.noise = noise;
  o.lidar = lidar;
  o.generator = "test";
  runSimulation(loadScene(scene), o);
  return dir;
}

using testutil::slurp;

TEST(SimRecorder, SameSeedSameBytes) {
  const fs::path a = simulate("urban_loop", 5, 6.0, "a", true);
  const fs::path b = simulate("urban_loop", 5, 6.0, "b", true);
  const fs::path c = simulate("urban_loop", 6, 6.0, "c", true);
  for (const char* f : {"lidar_imu.pcap", "wheels.log", "manifest.yaml", "ground_truth.tum", "liwo_wheel.dbc"}) {
    const std::string x = slurp(a / f);
    EXPECT_GT(x.size(), 100u) << f;
    EXPECT_TRUE(x == slurp(b / f)) << f << " differs between two runs with the same seed";
  }
  EXPECT_FALSE(slurp(a / "lidar_imu.pcap") == slurp(c / "lidar_imu.pcap")) << "the seed changes nothing";
}

// Every decoded point, moved into the world with the true pose at its own firing time, lies on a wall
// (|y| = 4), the ceiling (z = 5) or the floor (z = 0) of the tunnel: timing, angles and frames all agree.
TEST(SimRecorder, DecodedPointsLieOnTheScene) {
  const fs::path dir = simulate("corridor", 1, 12.0, "corridor", false);
  const RecordingManifest m = loadManifest(dir);
  EXPECT_EQ(m.lidar.model, "VLP16");
  const SimConfig cfg = loadScene("corridor");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 13.0);
  pcap::PcapReader reader;
  ASSERT_TRUE(reader.open((dir / m.lidar_imu_pcap).string())) << reader.error();
  velodyne::PacketDecoder decoder(velodyne::DecoderConfig{});
  std::vector<Point> points;
  pcap::UdpDatagram dg;
  int imu = 0, position = 0, packets = 0, checked = 0;
  double worst = 0, max_motion = 0;
  uint32_t last_seq = 0;
  while (reader.next(dg) == pcap::ReadStatus::Datagram) {
    if (dg.dst_port == m.imu.port) {
      const auto d = decodeImuDatagram(dg.payload);
      ASSERT_TRUE(d);
      if (imu > 0) {
        EXPECT_EQ(d->seq, last_seq + 1);
      }
      last_seq = d->seq;
      EXPECT_EQ(d->t_ns, dg.t_ns);
      if (d->t_ns - kSimEpochNs < 3'000'000'000) {  // standstill on flat ground: gravity straight up
        EXPECT_NEAR(d->acc_mps2[2], 9.80665, 1e-4);
        EXPECT_NEAR(std::abs(d->gyro_radps[0]) + std::abs(d->gyro_radps[2]), 0.0, 1e-7);
      }
      ++imu;
    } else if (dg.dst_port == m.lidar.position_port) {
      const auto p = velodyne::parsePositionPacket(dg.payload);
      ASSERT_TRUE(p);
      ASSERT_TRUE(p->rmc) << p->nmea;
      EXPECT_EQ(p->rmc->utc_ns / 1'000'000'000, dg.t_ns / 1'000'000'000);
      ++position;
    } else if (dg.dst_port == m.lidar.port) {
      points.clear();
      ASSERT_TRUE(decoder.decode(dg.payload, dg.t_ns, points));
      ++packets;
      for (size_t i = 0; i < points.size(); i += 7) {
        const Point& pt = points[i];
        const double t = (pt.t_ns - kSimEpochNs) * 1e-9;
        ASSERT_GE(t, 0.0);
        ASSERT_LE(pt.t_ns, dg.t_ns);  // fired before the packet was captured
        Eigen::Vector3d p;
        Eigen::Matrix3d R;
        traj.pose(t, p, R);
        const Eigen::Vector3d w = p + R * (m.lidar.T_imu_lidar * pt.xyz().cast<double>());
        const double dist = std::min({std::abs(std::abs(w.y()) - 4.0), std::abs(w.z() - 5.0), std::abs(w.z())});
        worst = std::max(worst, dist);
        max_motion = std::max(max_motion, p.x());
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10000);
  EXPECT_LT(worst, 0.01);
  EXPECT_GT(max_motion, 5.0);  // the vehicle really moved (and sweeps are distorted) during the recording
  EXPECT_NEAR(imu, 12.0 * m.imu.rate_hz + 1, 1);
  EXPECT_EQ(position, 13);
  EXPECT_NEAR(packets,
              12.0 / (velodyne::packetDurationNs(velodyne::Model::VLP16, velodyne::ReturnMode::Strongest) * 1e-9),
              2);
}

// Dual return: every firing is there twice; behind tree crowns the last return lies farther than the strongest.
TEST(SimRecorder, DualReturnPacketsDecode) {
  const fs::path dir = simulate("parking_lot", 4, 1.0, "dual", true);
  const RecordingManifest m = loadManifest(dir);
  ASSERT_EQ(m.lidar.return_mode, "dual");
  pcap::PcapReader reader;
  ASSERT_TRUE(reader.open((dir / m.lidar_imu_pcap).string())) << reader.error();
  velodyne::PacketDecoder decoder(velodyne::DecoderConfig{});
  std::vector<Point> points;
  std::vector<velodyne::PointInfo> infos;
  pcap::UdpDatagram dg;
  int packets = 0;
  while (reader.next(dg) == pcap::ReadStatus::Datagram) {
    if (dg.dst_port != m.lidar.port) continue;
    const auto summary = decoder.decode(dg.payload, dg.t_ns, points, &infos);
    ASSERT_TRUE(summary);
    EXPECT_EQ(summary->mode, velodyne::ReturnMode::Dual);
    ++packets;
  }
  int both = 0, last = 0, strongest = 0;
  for (const auto& i : infos) {
    both += i.ret == velodyne::ReturnTag::Both;
    last += i.ret == velodyne::ReturnTag::Last;
    strongest += i.ret == velodyne::ReturnTag::Strongest;
  }
  EXPECT_NEAR(packets,
              1.0 / (velodyne::packetDurationNs(velodyne::Model::VLP16, velodyne::ReturnMode::Dual) * 1e-9), 2);
  EXPECT_GT(both, 10000);
  EXPECT_GT(last, 0);  // tree crowns seen through (to something behind them: rarely, most go to the sky)
  EXPECT_EQ(last, strongest);
}

// The wheel frames decode, with the DBC named in the manifest, to the true rear-axle speed.
TEST(SimRecorder, WheelFramesDecodeToTrueSpeed) {
  const fs::path dir = simulate("parking_lot", 2, 30.0, "wheels", false, false);
  const RecordingManifest m = loadManifest(dir);
  const SimConfig cfg = loadScene("parking_lot");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 31.0);
  const DbcDatabase db = loadDbc(resolveInRecording(dir / "manifest.yaml", m.wheel.dbc));
  WheelDecoderConfig wc;
  wc.message_name = m.wheel.message;
  wc.left_signal = m.wheel.signal_left;
  wc.right_signal = m.wheel.signal_right;
  wc.counter_signal = m.wheel.signal_counter;
  wc.checksum_signal = m.wheel.signal_checksum;
  wc.checksum = m.wheel.checksum_kind == "liwo_sum8" ? WheelChecksumKind::LiwoSum8 : WheelChecksumKind::None;
  wc.ticks_per_rev = m.wheel.ticks_per_rev;
  wc.left_diameter_m = m.wheel.diameter_left_m;
  wc.right_diameter_m = m.wheel.diameter_right_m;
  WheelDecoder dec(db, wc);
  std::ifstream in(dir / m.wheels_log);
  CandumpReader reader(in);
  CandumpRecord rec;
  const double tick_mps = M_PI * m.wheel.diameter_left_m / m.wheel.ticks_per_rev * m.wheel.rate_hz;
  int samples = 0;
  double sum_err = 0, max_speed = 0;
  while (reader.next(rec)) {
    EXPECT_EQ(rec.iface, m.wheel.iface);
    const auto s = dec.push(rec.frame);
    if (!s) continue;
    // The decoder's sample is the mean over the last frame interval, stamped at its middle.
    const double t = (s->t_ns - kSimEpochNs) * 1e-9;
    const TrajectorySample ts = traj.sample(t);
    const double v = (ts.R.transpose() * ts.v).x();
    EXPECT_NEAR(s->speedMps(), v, 1.01 * tick_mps + 0.05) << t;
    sum_err += s->speedMps() - v;
    max_speed = std::max(max_speed, v);
    ++samples;
  }
  EXPECT_EQ(reader.errorCount(), 0);
  EXPECT_EQ(dec.stats().checksum_errors, 0);
  EXPECT_EQ(dec.stats().counter_gaps, 0);
  EXPECT_GT(dec.stats().checksums_seen, 1000);
  EXPECT_GT(samples, 1400);
  EXPECT_GT(max_speed, 3.0);
  EXPECT_LT(std::abs(sum_err / samples), 0.02);  // quantisation averages out: no bias
}

TEST(SimRecorder, GroundTruthFileMatchesTrajectory) {
  const fs::path dir = simulate("hills", 3, 12.0, "gt", true, false);
  const eval::Trajectory gt = eval::readTum(dir / "ground_truth.tum");
  ASSERT_EQ(gt.size(), 1201u);
  const SimConfig cfg = loadScene("hills");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 13.0);
  // The file holds the vehicle frame (the true wheel frame on the simulated IMU body); the manifest says so.
  EXPECT_EQ(loadManifest(dir / "manifest.yaml").ground_truth_frame, "vehicle");
  const Eigen::Isometry3d T_iv = cfg.wheel.T_imu_wheel;
  const eval::Trajectory gt_imu = recordingGroundTruth(dir, OutputFrame::kImu);
  ASSERT_EQ(gt_imu.size(), gt.size());
  for (size_t i = 0; i < gt.size(); i += 50) {
    const TrajectorySample s = traj.sample(i * 0.01);
    EXPECT_LT((gt[i].p - (s.p + s.R * T_iv.translation())).norm(), 1e-6) << i;
    EXPECT_LT(so3::log(gt[i].q.toRotationMatrix().transpose() * s.R * T_iv.linear()).norm(), 1e-6) << i;
    EXPECT_LT((gt_imu[i].p - s.p).norm(), 1e-6) << i;
    EXPECT_LT(so3::log(gt_imu[i].q.toRotationMatrix().transpose() * s.R).norm(), 1e-6) << i;
  }
  EXPECT_NEAR(gt.front().t_s, kSimEpochNs * 1e-9, 1e-6);
}

}  // namespace
}  // namespace liwo::sim
