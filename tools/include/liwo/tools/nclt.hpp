#pragma once
// Parsers of the University of Michigan North Campus Long-Term (NCLT) dataset in its native files (see
// docs/datasets.md for frames and units). Times are "utime", integer microseconds since the Unix epoch; the
// estimator types get t_ns = 1000 * utime. Errors are text::ParseError "FILE:LINE: ..." (binary: byte offsets).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "liwo/core/types.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo::nclt {

// sensors/ms25.csv: utime, mag x y z (Gauss), accel x y z (m/s^2, with gravity), rot rate x y z (rad/s), in the
// MS25 IMU frame (x forward, y right, z down on the Segway).
struct Ms25Sample {
  int64_t utime_us = 0;
  Eigen::Vector3d mag_gauss = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
};
std::vector<Ms25Sample> parseMs25(std::string_view text, const std::string& name);
std::vector<Ms25Sample> readMs25(const std::filesystem::path& path);
// As estimator input, axes unchanged (the caller applies its T_imu_* extrinsics).
std::vector<ImuSample> toImuSamples(const std::vector<Ms25Sample>& ms);

// sensors/wheels.csv: utime, left wheel speed, right wheel speed (m/s).
std::vector<WheelSample> parseWheels(std::string_view text, const std::string& name);
std::vector<WheelSample> readWheels(const std::filesystem::path& path);

// ground_truth/groundtruth_<date>.csv: utime, x y z (m), roll pitch heading (rad): the Segway body frame in the
// local NED-like map frame (x north, y east, z down). Rotation body -> map: R = Rz(heading) Ry(pitch) Rx(roll).
// Rows containing NaN (the files have some) are skipped and counted.
struct GroundTruthPose {
  int64_t utime_us = 0;
  Eigen::Vector3d xyz_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d rph_rad = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation() const;  // body -> map
};
struct GroundTruth {
  std::vector<GroundTruthPose> poses;
  std::size_t skipped_nan_rows = 0;
};
GroundTruth parseGroundTruth(std::string_view text, const std::string& name);
GroundTruth readGroundTruth(const std::filesystem::path& path);
// For liwo-eval: t_s = utime * 1e-6, pose as in the file (NED-like map frame).
eval::Trajectory toTrajectory(const GroundTruth& gt);

// velodyne_hits.bin: a sequence of packets, little-endian: 4 x uint16 magic 0xAD9C, uint32 num_hits, uint64
// utime, 4 bytes padding, then num_hits x {uint16 x, y, z; uint8 intensity; uint8 laser_id} with metres =
// 0.005 * raw - 100. Every point of a packet gets the packet's time; ring = laser_id (HDL-32E, 0..31).
struct VelodynePacket {
  int64_t utime_us = 0;
  uint64_t byte_offset = 0;  // of the packet header in the file
  std::vector<Point> points;
};
constexpr std::size_t kPacketHeaderBytes = 24;
constexpr std::size_t kHitBytes = 8;
constexpr uint32_t kMaxHitsPerPacket = 1u << 16;  // guards against a garbage count (real packets: <= 384)

// All packets of an in-memory file. Throws for a bad magic, an absurd hit count or a truncated packet.
std::vector<VelodynePacket> parseVelodyneHits(std::string_view bytes, const std::string& name);

// The same, streamed from a file (the real files are gigabytes).
class VelodyneHitsReader {
 public:
  explicit VelodyneHitsReader(const std::filesystem::path& path);
  // The next packet; false at a clean end of file. Throws text::ParseError on corrupt data.
  bool next(VelodynePacket& packet);

 private:
  std::string name_;
  std::ifstream in_;
  uint64_t offset_ = 0;
};

// velodyne_sync/<utime>.bin: hits only (no packet headers), same 8-byte layout and scaling; all points get
// t = utime (the file name); the sweep spans [utime - 100 ms, utime].
Sweep parseVelodyneSync(std::string_view bytes, const std::string& name, int64_t utime_us);
Sweep readVelodyneSync(const std::filesystem::path& path);

}  // namespace liwo::nclt
