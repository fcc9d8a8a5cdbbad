#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "liwo/tools/recording.hpp"

namespace liwo {
namespace {

std::filesystem::path tempDir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() /
           ("liwo_recording_test_" + std::to_string(::getpid()) + "_" + name);  // ctest may run cases in parallel
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

RecordingManifest sample() {
  RecordingManifest m;
  m.generator = "test";
  m.lidar.model = "HDL32E";
  m.lidar.return_mode = "dual";
  m.lidar.port = 2369;
  m.lidar.rpm = 900;
  m.lidar.T_imu_lidar.translation() = Eigen::Vector3d(0.1, -0.2, 1.3);
  m.lidar.T_imu_lidar.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  m.lidar.time_offset_ns = -1234;
  m.imu.port = 7001;
  m.imu.rate_hz = 100;
  m.imu.gyro_noise_density = 1.7e-4;
  m.imu.acc_noise_density = 2e-3;
  m.imu.gyro_bias_random_walk = 1.9e-5;
  m.imu.acc_bias_random_walk = 3e-4;
  m.wheel.dbc = "liwo_wheel.dbc";
  m.wheel.message = "WHEEL_PULSES";
  m.wheel.signal_left = "RL";
  m.wheel.signal_right = "RR";
  m.wheel.signal_counter = "CNT";
  m.wheel.signal_checksum = "SUM";
  m.wheel.checksum_kind = "liwo_sum8";
  m.wheel.ticks_per_rev = 96;
  m.wheel.diameter_left_m = 0.6512;
  m.wheel.diameter_right_m = 0.6498;
  m.wheel.track_width_m = 1.55;
  m.wheel.T_imu_wheel.translation() = Eigen::Vector3d(0, 0, -0.4);
  m.gravity_mps2 = Eigen::Vector3d(0, 0, -9.81);
  return m;
}

TEST(Recording, ManifestRoundTrip) {
  const auto dir = tempDir("roundtrip");
  const RecordingManifest m = sample();
  saveManifest(dir / "manifest.yaml", m);
  const RecordingManifest r = loadManifest(dir);  // the folder form
  EXPECT_EQ(r.version, 1);
  EXPECT_EQ(r.generator, m.generator);
  EXPECT_EQ(r.lidar.model, "HDL32E");
  EXPECT_EQ(r.lidar.return_mode, "dual");
  EXPECT_EQ(r.lidar.port, 2369);
  EXPECT_EQ(r.lidar.position_port, 8308);
  EXPECT_DOUBLE_EQ(r.lidar.rpm, 900);
  EXPECT_TRUE(r.lidar.T_imu_lidar.isApprox(m.lidar.T_imu_lidar, 1e-12));
  EXPECT_EQ(r.lidar.time_offset_ns, -1234);
  EXPECT_EQ(r.imu.port, 7001);
  EXPECT_DOUBLE_EQ(r.imu.gyro_noise_density, 1.7e-4);
  EXPECT_DOUBLE_EQ(r.imu.acc_bias_random_walk, 3e-4);
  EXPECT_EQ(r.wheel.iface, "vcan0");
  EXPECT_EQ(r.wheel.signal_counter, "CNT");
  EXPECT_EQ(r.wheel.signal_checksum, "SUM");
  EXPECT_EQ(r.wheel.checksum_kind, "liwo_sum8");
  EXPECT_EQ(r.wheel.kind, "pulse");
  EXPECT_EQ(r.wheel.ticks_per_rev, 96);
  EXPECT_DOUBLE_EQ(r.wheel.diameter_left_m, 0.6512);
  EXPECT_DOUBLE_EQ(r.wheel.track_width_m, 1.55);
  EXPECT_TRUE(r.wheel.T_imu_wheel.isApprox(m.wheel.T_imu_wheel, 1e-12));
  EXPECT_TRUE(r.gravity_mps2.isApprox(m.gravity_mps2));
  EXPECT_EQ(r.ground_truth, "ground_truth.tum");
  EXPECT_EQ(resolveInRecording(dir / "manifest.yaml", r.wheel.dbc), dir / "liwo_wheel.dbc");
  // Saving what was read and reading it again changes nothing (rotations up to the last bits).
  saveManifest(dir / "again.yaml", r);
  const RecordingManifest r2 = loadManifest(dir / "again.yaml");
  EXPECT_TRUE(r2.lidar.T_imu_lidar.isApprox(r.lidar.T_imu_lidar, 1e-14));
  EXPECT_EQ(r2.wheel.message, r.wheel.message);
  EXPECT_EQ(r2.imu.rate_hz, r.imu.rate_hz);
  EXPECT_EQ(r2.generator, r.generator);
}

// Replaces the rest of the first line containing `from` (from there on) by `to` in the saved manifest, and
// expects loadManifest to fail naming `key`. (No std::regex: g++ 12 warns inside it under ASan.)
void expectError(const std::string& name, const std::string& from, const std::string& to, const std::string& key) {
  const auto dir = tempDir(name);
  saveManifest(dir / "manifest.yaml", sample());
  std::ifstream in(dir / "manifest.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  in.close();
  std::string text = ss.str();
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "not found: " << from;
  text.replace(at, text.find('\n', at) - at, to);
  std::ofstream(dir / "manifest.yaml") << text;
  try {
    loadManifest(dir / "manifest.yaml");
    FAIL() << "no error for " << name;
  } catch (const ManifestError& e) {
    EXPECT_NE(std::string(e.what()).find("'" + key + "'"), std::string::npos) << e.what();
  }
}

TEST(Recording, ErrorsNameTheKey) {
  expectError("version", "version: 1", "version: 2", "version");
  expectError("model", "model: HDL32E", "model: HDL64", "sensors.lidar.model");
  expectError("port", "port: 7001", "port: 70000", "sensors.imu.port");
  expectError("rate", "rate_hz: 100", "rate_hz: -5", "sensors.imu.rate_hz");
  expectError("noise", "gyro_noise_density:", "gyro_noise_density: abc", "sensors.imu.gyro_noise_density");
  expectError("ticks", "ticks_per_rev: 96", "ticks_per_rev: 0", "sensors.wheel.ticks_per_rev");
  expectError("quat", "rotation_xyzw:", "rotation_xyzw: [0, 0, 0, 2]", "sensors.lidar.T_imu_lidar.rotation_xyzw");
  expectError("missing", "  dbc:", "  dbx: x", "sensors.wheel.dbc");
  expectError("gravity", "gravity_mps2:", "gravity_mps2: [0, 0]", "gravity_mps2");
  expectError("kind", "kind: pulse", "kind: hall", "sensors.wheel.kind");
  expectError("sum", "checksum_kind: liwo_sum8", "checksum_kind: crc99", "sensors.wheel.checksum_kind");
}

TEST(Recording, MissingFileAndBadYaml) {
  const auto dir = tempDir("bad");
  EXPECT_THROW(loadManifest(dir / "nope.yaml"), ManifestError);
  std::ofstream(dir / "manifest.yaml") << "format: [unclosed\n";
  EXPECT_THROW(loadManifest(dir), ManifestError);
  std::ofstream(dir / "manifest.yaml") << "- a list\n";
  EXPECT_THROW(loadManifest(dir), ManifestError);
}

}  // namespace
}  // namespace liwo
