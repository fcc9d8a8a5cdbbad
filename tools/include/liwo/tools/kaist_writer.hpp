#pragma once
// A liwo recording rewritten in the KAIST Complex Urban layout (the files openKaistDataset reads), to test the
// KAIST paths on drives with a known truth. The scans are cut the way a driver that publishes by time does:
// every scan_period_ns of firings, the first one starting at first_azimuth_deg. When the sensor's rotation
// period differs from scan_period_ns (a real VLP-16 at "600 rpm" turns in 99.9-100.1 ms), each scan begins
// where the previous one ended and the start angle wanders from scan to scan, as in the real dataset.
#include <cstdint>
#include <filesystem>

namespace liwo::kaist {

struct LayoutWriterOptions {
  double first_azimuth_deg = 0.0;       // Velodyne (clockwise) azimuth at which the first scan starts
  int64_t scan_period_ns = 100'000'000;  // firings per scan, in time
  int encoder_resolution = 4096;        // counts per wheel revolution in encoder.csv
  // global_pose.csv holds UTM-like coordinates: the ground truth plus this offset (the importer re-centres).
  double utm_east_m = 332000.0, utm_north_m = 4140000.0, utm_up_m = 18.0;
};

struct LayoutWriterStats {
  uint64_t scans = 0, points = 0, imu_samples = 0, encoder_samples = 0, poses = 0;
  double min_scan_rotation_deg = 0.0, max_scan_rotation_deg = 0.0;  // azimuth covered by one scan
  double first_scan_start_deg = 0.0, last_scan_start_deg = 0.0;
};

// Reads the recording folder (manifest.yaml, lidar_imu.pcap, wheels.log, ground_truth.tum) and writes
// out_dir/{calibration/{Vehicle2IMU,Vehicle2LeftVLP,EncoderParameter}.txt, sensor_data/{xsens_imu,encoder,
// data_stamp}.csv, sensor_data/VLP_left/<stamp_ns>.bin, global_pose.csv}. The vehicle frame is the recording's
// wheel frame (rear-axle centre); ground truth is written in it. Throws std::runtime_error naming the file.
LayoutWriterStats writeKaistLayout(const std::filesystem::path& recording_dir, const std::filesystem::path& out_dir,
                                   const LayoutWriterOptions& opt = {});

}  // namespace liwo::kaist
