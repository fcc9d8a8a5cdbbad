#pragma once
// KITTI odometry sequences: velodyne/NNNNNN.bin (float32 x y z reflectance), times.txt (s, optional),
// poses.txt (3x4 row-major camera-0 poses, optional), calib.txt (Tr: velodyne -> camera-0).
//
// KITTI odometry scans are already motion-compensated (with the OXTS GPS/IMU motion) to the instant the rotating
// laser faces forward, i.e. the camera trigger and the poses.txt time. Checked on ../shared/data/kitti00: every
// laser's ring starts and ends facing forward and is continuous there, while the ground rings break at the rear
// (azimuth 180 deg) by the distance driven in one rotation (0.83 m at 8.3 m/s): the rotation's real start/end was
// at the rear and the points were moved to the forward instant. Synthesising per-point times from azimuth and
// deskewing again would distort them twice (measured: ATE on frames 14-19 0.008 m -> 0.017-0.022 m). So every
// point gets the sweep's end time (alpha = 1 in eq. 10: the scan is rigid at t_end); sweeps are 100 ms long:
// [t_end - 0.1 s, t_end]. Without times.txt scans are 100 ms apart (KITTI's real spacing is ~103.6 ms; positions
// and drift are unaffected, only the time axis is).
//
// Ring index: the .bin lists the 64 lasers one after the other, top laser first, each counter-clockwise from
// straight ahead; readKittiScan numbers them 0..63 from the azimuth wrap.
//
// Ground truth caveat: in sequence 00 the first 15 poses (frames 0-14) advance by exactly the same motion every
// frame (0.859 m, the same 0.118 deg yaw), a constant-velocity fill, while the scans show the car accelerating
// from ~0.70 to ~0.85 m per frame and turning 0.13-0.30 deg per frame; from frame 14 on the scans and poses.txt
// agree to a centimetre (see tests/integration/core_kitti_test.cpp).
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

// Reads one scan as a sweep [t_end - 100 ms, t_end]; all points at t_end, ring from the azimuth wrap. Throws
// std::runtime_error when the file cannot be read or its size is not a multiple of 16 bytes.
Sweep readKittiScan(const std::filesystem::path& bin, int64_t t_end_ns, uint64_t seq);

// Ground truth camera-0 poses P_k converted to the velodyne frame: T_velo_k = Tr^-1 * P_k * Tr.
std::vector<Eigen::Isometry3d> kittiPosesToVelodyne(const std::vector<Eigen::Isometry3d>& cam_poses,
                                                    const Eigen::Isometry3d& T_cam_velo);

}  // namespace liwo::tools
