#pragma once
// Runs a simulation and writes a recording v1 folder (docs/recording.md): lidar_imu.pcap, wheels.log,
// manifest.yaml, ground_truth.tum and a copy of the wheel DBC; and sim_truth.yaml (true vs written calibration).
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "liwo/tools/sim_config.hpp"

namespace liwo::sim {

// All streams share one clock: ns since the Unix epoch, starting at a whole hour (Velodyne stamps are
// microseconds past the hour).
inline constexpr int64_t kSimEpochNs = 1'699'999'200'000'000'000;

struct SimOptions {
  uint64_t seed = 1;
  double duration_s = 60.0;
  std::filesystem::path out_dir;
  std::filesystem::path dbc_path;  // the wheel DBC (copied into the recording)
  std::string generator;           // written to the manifest
  bool noise = true;               // false: exact IMU (no noise, no biases), no LiDAR range noise/dropouts
  bool lidar = true;               // false: skip the LiDAR (fast IMU/wheel-only runs)
  double gt_rate_hz = 100.0;
  double position_packet_rate_hz = 1.0;
  // Debug: world points of the sweep starting at topview_t_s are collected into topview_points.
  double topview_t_s = -1.0;
  std::vector<Eigen::Vector3f>* topview_points = nullptr;
};

struct SimStats {
  uint64_t lidar_packets = 0, position_packets = 0, imu_datagrams = 0, wheel_frames = 0, gt_poses = 0;
  double max_horizontal_acc_mps2 = 0.0;
  size_t movers = 0, primitives = 0;
  double wall_s = 0.0;
};

// Names the DBC message and signals of the wheel frame (found by name patterns in the DBC).
struct WheelDbcNames {
  std::string message, left, right, counter, checksum;
};
WheelDbcNames findWheelSignals(const std::filesystem::path& dbc_path);

SimStats runSimulation(const SimConfig& cfg, const SimOptions& opt);

// Writes a top view (PGM, 8-bit, north up) of points within `half_extent_m` of `center` at `m_per_px`: ground
// returns dim, others brighter with height above `ground` (absolute z when null).
void writeTopViewPgm(const std::filesystem::path& path, const std::vector<Eigen::Vector3f>& points,
                     const Eigen::Vector2d& center, double half_extent_m, double m_per_px,
                     const Ground* ground = nullptr);

}  // namespace liwo::sim
