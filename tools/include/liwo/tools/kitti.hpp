#pragma once
// KITTI odometry sequences: velodyne/NNNNNN.bin (float32 x y z reflectance), times.txt (s, optional),
// poses.txt (3x4 row-major camera-0 poses, optional), calib.txt (Tr: velodyne -> camera-0).
//
// KITTI scans are already motion-compensated and carry no per-point time, so every point gets the sweep's end time
// (alpha = 1 in eq. 10: the scan is rigid at t_end). Sweeps are 100 ms long: [t_end - 0.1 s, t_end].
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "liwo/core/types.hpp"

namespace liwo::tools {

struct KittiSequence {
  std::filesystem::path dir;
  std::vector<std::filesystem::path> scans;                      // sorted by name
  std::vector<int64_t> t_ns;                                     // one per scan: times.txt, else k * 100 ms
  Eigen::Isometry3d T_cam_velo = Eigen::Isometry3d::Identity();  // calib.txt Tr (identity when absent)
  bool has_calib = false;
  std::vector<Eigen::Isometry3d> gt_velo;  // ground truth of the velodyne in its first frame (empty if no poses)
};

constexpr int64_t kKittiSweepNs = 100'000'000;

// True when `dir` holds a velodyne/ folder with .bin files.
bool isKittiSequence(const std::filesystem::path& dir);

// Reads the index, times, calibration and ground truth. Throws std::runtime_error naming the file and line on
// malformed input (e.g. a poses.txt line without 12 numbers, times.txt not matching the scan count).
KittiSequence openKitti(const std::filesystem::path& dir);

// Reads one scan as a sweep [t_end - 100 ms, t_end]; all points at t_end. Throws std::runtime_error when the file
// cannot be read or its size is not a multiple of 16 bytes.
Sweep readKittiScan(const std::filesystem::path& bin, int64_t t_end_ns, uint64_t seq);

// Ground truth camera-0 poses P_k converted to the velodyne frame: T_velo_k = Tr^-1 * P_k * Tr.
std::vector<Eigen::Isometry3d> kittiPosesToVelodyne(const std::vector<Eigen::Isometry3d>& cam_poses,
                                                    const Eigen::Isometry3d& T_cam_velo);

}  // namespace liwo::tools
