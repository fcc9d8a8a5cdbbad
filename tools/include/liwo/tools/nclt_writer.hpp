#pragma once
// A liwo recording rewritten in the NCLT layout (the files openNcltDataset reads), to test the NCLT paths on
// drives with a known truth: sensors/ms25.csv (the IMU in x forward, y right, z down), sensors/wheels.csv,
// velodyne_data/velodyne_hits.bin (one hits packet per Velodyne packet, stamped with its first firing, points
// in NCLT's Velodyne frame: the recording's LiDAR points moved by ncltTImuLidar()^-1 * T_imu_lidar, exact when
// the recording's LiDAR sits where NCLT's does) and ground_truth/groundtruth_<date>.csv (the IMU frame, NCLT's
// body frame, in a north-east-down map). Throws std::runtime_error naming the file.
#include <cstdint>
#include <filesystem>

namespace liwo::nclt {

struct LayoutWriterStats {
  uint64_t packets = 0, points = 0, imu_samples = 0, wheel_samples = 0, poses = 0, out_of_range = 0;
};

LayoutWriterStats writeNcltLayout(const std::filesystem::path& recording_dir, const std::filesystem::path& out_dir);

}  // namespace liwo::nclt
