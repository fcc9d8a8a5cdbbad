#pragma once
// Parsers of the KAIST Complex Urban dataset in its native files (see docs/datasets.md for frames and units).
// Each parse* function takes the file text (or bytes) and the name to use in messages; read* reads the file.
// Errors are text::ParseError "FILE:LINE: ..." (or "FILE: ..." for binary files, naming the byte offset).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "liwo/core/types.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo::kaist {

// sensor_data/encoder.csv: stamp_ns,left_count,right_count (cumulative counts of the rear wheel encoders).
struct EncoderSample {
  int64_t t_ns = 0;
  int64_t left_count = 0;
  int64_t right_count = 0;
};
std::vector<EncoderSample> parseEncoder(std::string_view text, const std::string& name);
std::vector<EncoderSample> readEncoder(const std::filesystem::path& path);

// calibration/EncoderParameter.txt: "Encoder resolution: N", "Encoder left wheel diameter: D", "Encoder right
// wheel diameter: D", "Encoder wheel base: B" (counts per revolution, metres).
struct EncoderCalibration {
  double resolution = 0.0;  // counts per wheel revolution
  double left_diameter_m = 0.0;
  double right_diameter_m = 0.0;
  double wheel_base_m = 0.0;
};
EncoderCalibration parseEncoderCalibration(std::string_view text, const std::string& name);
EncoderCalibration readEncoderCalibration(const std::filesystem::path& path);

// Wheel speeds from consecutive encoder samples: pi * diameter * delta_count / resolution / delta_t, stamped at
// the middle of each interval (the mean speed over it). Pairs with equal stamps are skipped.
std::vector<WheelSample> wheelSpeeds(const std::vector<EncoderSample>& enc, const EncoderCalibration& cal);

// sensor_data/xsens_imu.csv: stamp_ns, qx qy qz qw (orientation from the Xsens filter), euler x y z, then in the
// 17-column form gyro x y z (rad/s), acc x y z (m/s^2, with gravity), mag x y z (Xsens normalised units).
// The 8-column form (older sequences) carries no raw gyro/acc: has_raw = false.
struct XsensSample {
  int64_t t_ns = 0;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d euler = Eigen::Vector3d::Zero();
  bool has_raw = false;
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d mag = Eigen::Vector3d::Zero();
};
std::vector<XsensSample> parseXsensImu(std::string_view text, const std::string& name);
std::vector<XsensSample> readXsensImu(const std::filesystem::path& path);
// The samples with raw data, as estimator input (IMU frame).
std::vector<ImuSample> toImuSamples(const std::vector<XsensSample>& xs);

// sensor_data/data_stamp.csv: stamp_ns,sensor_name — the playback order of every sensor message.
struct StampEntry {
  int64_t t_ns = 0;
  std::string sensor;
};
std::vector<StampEntry> parseDataStamp(std::string_view text, const std::string& name);
std::vector<StampEntry> readDataStamp(const std::filesystem::path& path);

// calibration/Vehicle2*.txt: "R: r11 r12 r13 r21 ... r33" and "T: x y z" lines (other lines such as "RPY:" and
// comments are ignored). Returns T_vehicle_sensor: p_vehicle = R p_sensor + T. R must be a rotation (1e-3).
Eigen::Isometry3d parseExtrinsic(std::string_view text, const std::string& name);
Eigen::Isometry3d readExtrinsic(const std::filesystem::path& path);

// global_pose.csv: stamp_ns, then the 3x4 matrix [R | t] row-major: the vehicle pose in the global frame.
struct GlobalPose {
  int64_t t_ns = 0;
  Eigen::Isometry3d T_world_vehicle = Eigen::Isometry3d::Identity();
};
std::vector<GlobalPose> parseGlobalPose(std::string_view text, const std::string& name);
std::vector<GlobalPose> readGlobalPose(const std::filesystem::path& path);
// For liwo-eval / writeTum: t_s = t_ns * 1e-9, the vehicle pose as in the file (global frame, not re-centred).
eval::Trajectory toTrajectory(const std::vector<GlobalPose>& poses);

// sensor_data/VLP_left|VLP_right/<stamp_ns>.bin: float32 x y z reflectance per point, little-endian, sensor frame
// (x forward, y left, z up). The stamp (file name) is the time of the sweep's LAST point (its last packet). The
// sensor turns clockwise seen from above at the nominal rate (360 deg per period_ns). Per-point time, from the
// file itself (docs/datasets.md):
// - firing order (the points are written as fired: their clockwise azimuth, unwrapped along the file, turns once
//   steadily, 330..390 deg with under 1 % of points more than 5 deg behind): t = stamp - (rotation from the point
//   to the last point) / rate. The scan may begin at any azimuth and cover a little more or less than a turn.
// - any other order: t = stamp - period * (1 - a / 360deg) with a the clockwise angle from the first point;
//   points up to 1 deg counter-clockwise of the first point (firing jitter) get a = 0.
// t_begin_ns is the earliest point's time (firing order) or stamp - period. ring = the VLP-16 laser from the
// elevation (-15..15 deg in 2 deg steps).
struct VelodyneOptions {
  int64_t period_ns = 100'000'000;  // 10 Hz
};
struct VelodyneBinInfo {
  bool firing_order = false;  // which of the two conventions above timed the points
  double turn_deg = 0.0;      // the azimuth unwrapped along the file, first to furthest point
};
Sweep parseVelodyneBin(std::string_view bytes, const std::string& name, int64_t stamp_ns,
                       const VelodyneOptions& opt = {}, VelodyneBinInfo* info = nullptr);
// Reads <dir>/<stamp_ns>.bin; the stamp comes from the file name (an error when it is not an integer).
Sweep readVelodyneBin(const std::filesystem::path& path, const VelodyneOptions& opt = {},
                      VelodyneBinInfo* info = nullptr);

}  // namespace liwo::kaist
