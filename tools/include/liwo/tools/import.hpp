#pragma once
// Datasets in their native layouts (KAIST Complex Urban, NCLT) as estimator input, and their conversion to a
// liwo recording v1 (docs/recording.md, docs/import.md). One Dataset struct serves both liwo-run (native reading)
// and liwo-import (writing a recording), so the two see the same samples in the same frames.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "liwo/core/types.hpp"
#include "liwo/drivers/velodyne_calibration.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo::import {

// Rolling wheel encoder counts (KAIST); written to the recording as WHEEL_PULSES frames without loss.
struct PulseSample {
  int64_t t_ns = 0;
  int64_t left = 0, right = 0;
};

struct Dataset {
  std::string format;  // "kaist" | "nclt"
  std::filesystem::path dir;
  velodyne::Model lidar_model = velodyne::Model::VLP16;
  double lidar_rpm = 600.0;
  // Every frame is REP-103 (x forward, y left, z up); the IMU frame is the estimator's body frame.
  Eigen::Isometry3d T_imu_lidar = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_imu_wheel = Eigen::Isometry3d::Identity();  // rear-axle centre (KAIST: the vehicle frame)
  // The vehicle frame (base_link): the frame the data set's ground truth is given in (KAIST: its vehicle frame,
  // NCLT: the Segway body frame, which is the MS25's).
  Eigen::Isometry3d T_imu_vehicle = Eigen::Isometry3d::Identity();
  std::vector<ImuSample> imu;                                // IMU frame, time order
  double imu_rate_hz = 100.0;                                // from the median sample interval
  double gyro_noise_density = 0.0, acc_noise_density = 0.0;  // datasheet-order values (docs/import.md)
  double gyro_bias_random_walk = 0.0, acc_bias_random_walk = 0.0;
  std::vector<WheelSample> wheel;   // speeds (m/s) for the estimator (KAIST: from the encoder counts)
  std::vector<PulseSample> pulses;  // KAIST only: the raw counts (empty for NCLT, whose file has speeds)
  int ticks_per_rev = 0;
  double diameter_left_m = 0.0, diameter_right_m = 0.0, track_width_m = 0.0;
  double wheel_rate_hz = 50.0;
  eval::Trajectory ground_truth;  // the vehicle frame in a world frame with z up, first position at the origin
  std::string ground_truth_source;
  // Streams the LiDAR sweeps (LiDAR frame, per-point times) in time order; false at the end.
  std::function<bool(Sweep&)> next_sweep;
  std::size_t sweep_count = 0;  // 0 when not known in advance
};

// KAIST Complex Urban: calibration/{Vehicle2IMU,Vehicle2LeftVLP,EncoderParameter}.txt,
// sensor_data/{xsens_imu,encoder}.csv, sensor_data/VLP_left/*.bin, global_pose.csv (optional).
// Throws text::ParseError (FILE:LINE) or std::runtime_error naming the missing file.
// cut_azimuth_deg: where the scans are re-cut into rotations (default 0, as the recording reader).
Dataset openKaistDataset(const std::filesystem::path& dir, std::optional<double> cut_azimuth_deg = std::nullopt);

// NCLT: sensors/{ms25,wheels}.csv, ground_truth/groundtruth_*.csv (optional), and the LiDAR either as
// velodyne_data/[<date>/]velodyne_hits.bin (preferred: per-packet times) or velodyne_sync/*.bin.
Dataset openNcltDataset(const std::filesystem::path& dir, std::optional<double> cut_azimuth_deg = std::nullopt);

// The NCLT extrinsics we assume (docs/import.md): Velodyne -> body from the dataset's published sensor-to-body
// transform, MS25 at the body origin with the body's axes; both converted from x fwd/y right/z down to REP-103.
Eigen::Isometry3d ncltTImuLidar();

// ---- LiDAR points -> Velodyne data packets ----
// Points with per-point times are placed into the sensor's firing grid: firing sequence k starts at
// t0 + k * sequencePeriodNs(model); a point goes to the sequence its time (minus its laser's firing offset) falls
// in, and to the laser whose nominal elevation is closest to its own. What the decoder gives back differs from
// the input by: range rounded to distanceResolutionM (2 mm), elevation snapped to the laser's nominal angle,
// azimuth re-derived from the sequence azimuth and the rotation rate (a few hundredths of a degree when the
// input follows the rotation), time moved by up to half a firing period (< 30 us) plus 0.5 us (us packet
// stamps). A point whose laser is taken in its firing goes to the neighbouring firing when that one is free
// (`moved`: time off by up to one firing period), else it is dropped (`collisions`).
struct PacketizerStats {
  uint64_t points_in = 0, points_encoded = 0;
  uint64_t moved = 0;         // placed in the neighbouring firing (its own was taken for that laser)
  uint64_t collisions = 0;    // same laser and firing (and neighbour) as earlier points: dropped
  uint64_t late = 0;          // older than a firing already written (out-of-order input)
  uint64_t out_of_range = 0;  // range beyond the packet's 16-bit field, zero or non-finite
  uint64_t packets = 0;
};

struct EncodedPacket {
  int64_t capture_t_ns = 0;  // just after its last firing (what a capture would record)
  std::array<uint8_t, 1206> bytes{};
};

class PointPacketizer {
 public:
  PointPacketizer(velodyne::Model model, double rpm);
  // Adds the points of one sweep (time order not required within it). Packets that can no longer change (all
  // their firings before this sweep's earliest point) are handed to `emit` in time order.
  void add(const std::vector<Point>& points, const std::function<void(const EncodedPacket&)>& emit);
  // Emits everything still pending.
  void finish(const std::function<void(const EncodedPacket&)>& emit);
  const PacketizerStats& stats() const { return stats_; }

 private:
  struct Slot {
    std::array<float, 32> range{};
    std::array<uint8_t, 32> intensity{};
    double az_sum = 0.0;  // of (point azimuth - rotation since the sequence start), relative to az_ref
    double az_ref = 0.0;
    int az_n = 0;
  };
  void flushBefore(int64_t slot, const std::function<void(const EncodedPacket&)>& emit);
  void emitPacket(int64_t packet, const std::function<void(const EncodedPacket&)>& emit);
  int nearestLaser(double elevation_deg) const;

  velodyne::Model model_;
  double deg_per_ns_;
  int64_t seq_ns_;
  int per_packet_;
  bool started_ = false;
  int64_t t0_ns_ = 0;             // start of sequence 0 (a whole microsecond)
  int64_t next_packet_ = 0;       // packets before this one were emitted (or skipped as empty)
  std::map<int64_t, Slot> open_;  // firing index -> content
  std::array<double, 32> elevation_deg_{};
  PacketizerStats stats_;
};

// ---- Recording writer ----
struct ImportStats {
  uint64_t sweeps = 0, imu_datagrams = 0, wheel_frames = 0, gt_poses = 0;
  PacketizerStats lidar;
};
// Writes out_dir/{manifest.yaml, lidar_imu.pcap, wheels.log, ground_truth.tum, liwo_wheel.dbc}. The wheel DBC is
// dbc_path (config/dbc/liwo_wheel.dbc): WHEEL_PULSES when the dataset has pulse counts, else WHEEL_SPEEDS_BE.
ImportStats writeRecording(Dataset& ds, const std::filesystem::path& out_dir,
                           const std::filesystem::path& dbc_path, const std::string& generator);

// Median interval of increasing stamps as a rate (fallback when fewer than two).
double medianRateHz(const std::vector<int64_t>& t_ns, double fallback_hz);

}  // namespace liwo::import
