// KAIST Complex Urban in its native layout -> import::Dataset (frames and units: docs/datasets.md,
// docs/import.md).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>

#include "liwo/tools/import.hpp"
#include "liwo/tools/kaist.hpp"
#include "liwo/tools/line_parser.hpp"

namespace liwo::import {
namespace fs = std::filesystem;

namespace {

fs::path need(const fs::path& p, const char* what) {
  if (!fs::exists(p)) throw std::runtime_error(fmt::format("{}: missing ({})", p.string(), what));
  return p;
}

// The ground truth of the vehicle frame (the file's own), shifted so that it starts at the origin (UTM
// coordinates are ~1e6 m).
eval::Trajectory vehicleGroundTruth(const std::vector<kaist::GlobalPose>& poses) {
  eval::Trajectory gt;
  gt.reserve(poses.size());
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Isometry3d& T = poses[i].T_world_vehicle;
    if (i == 0) origin = T.translation();
    const double t_s = 1e-9 * static_cast<double>(poses[i].t_ns);
    if (!gt.empty() && t_s <= gt.back().t_s) continue;  // TUM needs strictly increasing times
    gt.push_back({t_s, T.translation() - origin, Eigen::Quaterniond(T.linear()).normalized()});
  }
  return gt;
}

// The scans re-cut into rotations where the clockwise azimuth crosses the cut angle (default 0, straight ahead),
// as the sweep assembler cuts a recording's packets: the scan files begin wherever the driver cut them, so without
// this the native and the imported paths would estimate different sweeps of the same drive. Files not in firing
// order (docs/datasets.md) cannot be re-cut and stay one sweep each.
class RotationCutter {
 public:
  RotationCutter(std::shared_ptr<std::vector<std::pair<int64_t, fs::path>>> files, double cut_azimuth_deg)
      : files_(std::move(files)), cut_deg_(cut_azimuth_deg) {}

  bool next(Sweep& out) {
    if (pending_file_) {
      out = std::move(*pending_file_);
      pending_file_.reset();
      out.seq = seq_++;
      return true;
    }
    for (;;) {
      while (pos_ < buffer_.points.size()) {
        const Point& p = buffer_.points[pos_];
        double az = clockwiseDeg(p) - cut_deg_;  // azimuth past the cut, [0, 360)
        if (az < 0.0) az += 360.0;
        const bool wrapped = have_prev_ && az + 180.0 < prev_az_;
        prev_az_ = az;
        have_prev_ = true;
        if (wrapped && !current_.points.empty()) return emit(out);
        current_.points.push_back(p);
        ++pos_;
      }
      if (file_ >= files_->size()) {
        if (current_.points.empty()) return false;
        return emit(out);
      }
      kaist::VelodyneBinInfo info;
      buffer_ = kaist::readVelodyneBin((*files_)[file_++].second, {}, &info);
      pos_ = 0;
      if (!info.firing_order) {  // one sweep per file, as the reader timed it
        if (!current_.points.empty()) {
          pending_file_ = std::move(buffer_);
          buffer_ = {};
          have_prev_ = false;
          return emit(out);
        }
        out = std::move(buffer_);
        buffer_ = {};
        out.seq = seq_++;
        have_prev_ = false;
        return true;
      }
    }
  }

 private:
  static double clockwiseDeg(const Point& p) {
    const double a = -std::atan2(static_cast<double>(p.y), static_cast<double>(p.x)) * 180.0 / M_PI;
    return a < 0.0 ? a + 360.0 : a;
  }
  bool emit(Sweep& out) {
    out = Sweep{};
    out.points = std::move(current_.points);
    current_.points.clear();
    out.t_begin_ns = INT64_MAX;
    out.t_end_ns = INT64_MIN;
    for (const Point& p : out.points) {
      out.t_begin_ns = std::min(out.t_begin_ns, p.t_ns);
      out.t_end_ns = std::max(out.t_end_ns, p.t_ns);
    }
    out.seq = seq_++;
    return true;
  }

  std::shared_ptr<std::vector<std::pair<int64_t, fs::path>>> files_;
  double cut_deg_;
  std::size_t file_ = 0, pos_ = 0;
  Sweep buffer_, current_;
  std::optional<Sweep> pending_file_;
  double prev_az_ = 0.0;
  bool have_prev_ = false;
  uint64_t seq_ = 0;
};

}  // namespace

Dataset openKaistDataset(const fs::path& dir, std::optional<double> cut_azimuth_deg) {
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + ": not a folder (a KAIST sequence folder)");
  const fs::path cal = dir / "calibration", sd = dir / "sensor_data";
  Dataset ds;
  ds.format = "kaist";
  ds.dir = dir;
  ds.lidar_model = velodyne::Model::VLP16;
  ds.lidar_rpm = 600.0;  // the dataset's VLP-16s run at 10 Hz

  const Eigen::Isometry3d T_vehicle_imu =
      kaist::readExtrinsic(need(cal / "Vehicle2IMU.txt", "IMU extrinsic calibration"));
  const Eigen::Isometry3d T_vehicle_lidar =
      kaist::readExtrinsic(need(cal / "Vehicle2LeftVLP.txt", "left VLP-16 extrinsic calibration"));
  ds.T_imu_lidar = T_vehicle_imu.inverse() * T_vehicle_lidar;
  ds.T_imu_wheel = T_vehicle_imu.inverse();  // assumed: the vehicle frame is the rear-axle centre
  ds.T_imu_vehicle = ds.T_imu_wheel;

  const fs::path imu_path = need(sd / "xsens_imu.csv", "Xsens IMU");
  ds.imu = kaist::toImuSamples(kaist::readXsensImu(imu_path));
  if (ds.imu.empty())
    throw std::runtime_error(imu_path.string() +
                             ": no raw gyro/accelerometer columns (the 8-column form has orientation only)");
  std::vector<int64_t> t;
  for (const ImuSample& s : ds.imu) t.push_back(s.t_ns);
  ds.imu_rate_hz = medianRateHz(t, 100.0);
  // Xsens MTi-300 datasheet order of magnitude (0.01 deg/s/sqrt(Hz), 60 ug/sqrt(Hz)); walks as usually tuned.
  ds.gyro_noise_density = 1.7e-4;
  ds.acc_noise_density = 6e-4;
  ds.gyro_bias_random_walk = 1e-5;
  ds.acc_bias_random_walk = 1e-4;

  const kaist::EncoderCalibration enc_cal =
      kaist::readEncoderCalibration(need(cal / "EncoderParameter.txt", "wheel encoder calibration"));
  const fs::path enc_path = need(sd / "encoder.csv", "wheel encoder counts");
  const std::vector<kaist::EncoderSample> enc = kaist::readEncoder(enc_path);
  if (enc.size() < 2) throw std::runtime_error(enc_path.string() + ": fewer than two encoder samples");
  ds.wheel = kaist::wheelSpeeds(enc, enc_cal);
  t.clear();
  for (const kaist::EncoderSample& e : enc) {
    ds.pulses.push_back({e.t_ns, e.left_count, e.right_count});
    t.push_back(e.t_ns);
  }
  ds.wheel_rate_hz = medianRateHz(t, 100.0);
  ds.ticks_per_rev = static_cast<int>(std::lround(enc_cal.resolution));
  if (ds.ticks_per_rev <= 0 || std::abs(enc_cal.resolution - ds.ticks_per_rev) > 1e-9)
    throw std::runtime_error(fmt::format("{}: encoder resolution {} is not a positive whole number of counts",
                                         (cal / "EncoderParameter.txt").string(), enc_cal.resolution));
  ds.diameter_left_m = enc_cal.left_diameter_m;
  ds.diameter_right_m = enc_cal.right_diameter_m;
  ds.track_width_m = enc_cal.wheel_base_m;

  if (fs::exists(dir / "global_pose.csv")) {
    ds.ground_truth = vehicleGroundTruth(kaist::readGlobalPose(dir / "global_pose.csv"));
    ds.ground_truth_source = (dir / "global_pose.csv").string();
  }

  // Sweeps: VLP_left/<stamp_ns>.bin in stamp order.
  const fs::path vlp = need(sd / "VLP_left", "left VLP-16 point files");
  auto files = std::make_shared<std::vector<std::pair<int64_t, fs::path>>>();
  for (const auto& e : fs::directory_iterator(vlp)) {
    if (e.path().extension() != ".bin") continue;
    int64_t stamp = 0;
    if (!text::parseInt64(e.path().stem().string(), stamp))
      throw text::ParseError(e.path().string(), 0, "file name is not <stamp_ns>.bin");
    files->emplace_back(stamp, e.path());
  }
  if (files->empty()) throw std::runtime_error(vlp.string() + ": no <stamp_ns>.bin files");
  std::sort(files->begin(), files->end());
  ds.sweep_count = files->size();
  auto cutter = std::make_shared<RotationCutter>(files, cut_azimuth_deg.value_or(0.0));
  ds.next_sweep = [cutter](Sweep& out) { return cutter->next(out); };
  return ds;
}

}  // namespace liwo::import
