#pragma once
// Recording format v1 (docs/recording.md): a folder with lidar_imu.pcap, wheels.log, manifest.yaml and
// ground_truth.tum. The manifest says which sensor sits where and how to decode each stream.
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

namespace liwo {

inline constexpr int kRecordingFormatVersion = 1;

struct LidarManifest {
  std::string model = "VLP16";            // VLP16 | VLP32C | HDL32E
  std::string return_mode = "strongest";  // strongest | last | dual
  int port = 2368;                        // UDP port of the data packets
  int position_port = 8308;               // UDP port of the position (NMEA) packets
  double rpm = 600.0;
  Eigen::Isometry3d T_imu_lidar = Eigen::Isometry3d::Identity();
  int64_t time_offset_ns = 0;  // t_imu_clock = t_lidar_stamp + offset
};

struct ImuManifest {
  int port = 7000;
  double rate_hz = 200.0;
  double gyro_noise_density = 0.0;     // rad/s/sqrt(Hz)
  double acc_noise_density = 0.0;      // m/s^2/sqrt(Hz)
  double gyro_bias_random_walk = 0.0;  // rad/s^2/sqrt(Hz)
  double acc_bias_random_walk = 0.0;   // m/s^3/sqrt(Hz)
  int64_t time_offset_ns = 0;
};

struct WheelManifest {
  std::string iface = "vcan0";
  std::string dbc;      // path of the DBC file, relative to the recording folder unless absolute
  std::string message;  // DBC message name of the wheel frame
  std::string signal_left;
  std::string signal_right;
  std::string signal_counter;          // message counter signal ("" = none)
  std::string signal_checksum;         // checksum signal ("" = none)
  std::string checksum_kind = "none";  // none | liwo_sum8 (docs/can.md)
  std::string kind = "pulse";          // pulse: rollover tick counters; speed: wheel speeds
  int ticks_per_rev = 0;               // pulse kind only
  double rate_hz = 50.0;
  double diameter_left_m = 0.0;
  double diameter_right_m = 0.0;
  double track_width_m = 0.0;
  Eigen::Isometry3d T_imu_wheel = Eigen::Isometry3d::Identity();  // wheel frame: rear-axle centre on the ground
  int64_t time_offset_ns = 0;
};

struct RecordingManifest {
  int version = kRecordingFormatVersion;
  std::string lidar_imu_pcap = "lidar_imu.pcap";
  std::string wheels_log = "wheels.log";
  LidarManifest lidar;
  ImuManifest imu;
  WheelManifest wheel;
  // The vehicle frame (base_link) of outputs and ground truth; unset: the wheel frame (rear-axle centre).
  std::optional<Eigen::Isometry3d> T_imu_vehicle;
  Eigen::Vector3d gravity_mps2 = Eigen::Vector3d(0.0, 0.0, -9.80665);  // in the world (ground-truth) frame
  std::string ground_truth = "ground_truth.tum";                       // "" = none
  std::string ground_truth_frame = "vehicle";                          // vehicle | imu: whose poses it holds
  std::string generator;  // who wrote it (e.g. "liwo-sim scene=urban_loop seed=1"); informational
};

// Thrown by loadManifest: the message names the file, the key and what is wrong with it.
struct ManifestError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Reads manifest.yaml (a path to the file or to the recording folder).
RecordingManifest loadManifest(const std::filesystem::path& path);
// Writes m to path (a file path; the folder must exist). Throws std::runtime_error on I/O failure.
void saveManifest(const std::filesystem::path& path, const RecordingManifest& m);

// A path from the manifest resolved against the recording folder.
std::filesystem::path resolveInRecording(const std::filesystem::path& manifest_path, const std::string& rel);

}  // namespace liwo
