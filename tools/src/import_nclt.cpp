// NCLT in its native layout -> import::Dataset (frames and units: docs/datasets.md, docs/import.md).
#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "liwo/tools/import.hpp"
#include "liwo/tools/line_parser.hpp"
#include "liwo/tools/nclt.hpp"

namespace liwo::import {
namespace fs = std::filesystem;

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRpm = 600.0;  // the HDL-32E runs at 10 Hz in NCLT

// x forward, y right, z down (the Segway body, the MS25, the NED-like map) <-> REP-103: flip y and z.
const Eigen::Matrix3d& flipYZ() {
  static const Eigen::Matrix3d F = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  return F;
}

fs::path need(const fs::path& p, const char* what) {
  if (!fs::exists(p)) throw std::runtime_error(fmt::format("{}: missing ({})", p.string(), what));
  return p;
}

// The first existing path among dir/<rel> and dir/velodyne_data/<date>/<rel> (the download's two layouts).
std::optional<fs::path> findLidar(const fs::path& dir, const std::string& rel) {
  for (const fs::path& base : {dir / "velodyne_data", dir}) {
    if (fs::exists(base / rel)) return base / rel;
    if (!fs::is_directory(base)) continue;
    std::vector<fs::path> subs;
    for (const auto& e : fs::directory_iterator(base))
      if (e.is_directory() && fs::exists(e.path() / rel)) subs.push_back(e.path() / rel);
    std::sort(subs.begin(), subs.end());
    if (!subs.empty()) return subs.front();
  }
  return std::nullopt;
}

double clockwiseAzimuthDeg(const Point& p) {
  const double a = std::atan2(-static_cast<double>(p.y), static_cast<double>(p.x)) * 180.0 / std::numbers::pi;
  return a < 0.0 ? a + 360.0 : a;
}
double wrap180(double d) {
  d = std::fmod(d, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

// velodyne_hits.bin stamps a whole packet with one utime: spread its hits over the time the sensor took to turn
// through their azimuths, taking utime as the packet's first firing (docs/import.md).
void timeHitsByAzimuth(nclt::VelodynePacket& pk) {
  if (pk.points.empty()) return;
  const double ref = clockwiseAzimuthDeg(pk.points.front());
  std::vector<double> d(pk.points.size());
  double d_min = 0.0;
  for (std::size_t i = 0; i < pk.points.size(); ++i)
    d_min = std::min(d_min, d[i] = wrap180(clockwiseAzimuthDeg(pk.points[i]) - ref));
  const double ns_per_deg = 60e9 / (kRpm * 360.0);
  for (std::size_t i = 0; i < pk.points.size(); ++i)
    pk.points[i].t_ns += static_cast<int64_t>(std::llround((d[i] - d_min) * ns_per_deg));
}

// Rotations from the packet stream: a new sweep starts when the packets' first azimuth crosses the cut angle.
struct HitsSweeps {
  HitsSweeps(const fs::path& p, double cut) : reader(p), cut_deg(cut) {}
  nclt::VelodyneHitsReader reader;
  std::optional<nclt::VelodynePacket> pending;
  double cut_deg;
  double last_az = -1.0;
  uint64_t seq = 0;

  bool next(Sweep& out) {
    out = Sweep{};
    out.seq = seq;
    bool any = false;
    nclt::VelodynePacket pk;
    while (true) {
      if (pending) {  // already timed when it was read
        pk = std::move(*pending);
        pending.reset();
      } else if (!reader.next(pk)) {
        break;
      } else {
        if (pk.points.empty()) continue;
        timeHitsByAzimuth(pk);
      }
      double az = clockwiseAzimuthDeg(pk.points.front()) - cut_deg;  // past the cut, [0, 360)
      if (az < 0.0) az += 360.0;
      const bool wrapped = last_az >= 0.0 && az + 180.0 < last_az;
      last_az = az;
      if (wrapped && any) {
        pending = std::move(pk);
        break;
      }
      out.points.insert(out.points.end(), pk.points.begin(), pk.points.end());
      any = true;
    }
    if (!any) return false;
    const auto [lo, hi] = std::minmax_element(out.points.begin(), out.points.end(),
                                              [](const Point& a, const Point& b) { return a.t_ns < b.t_ns; });
    out.t_begin_ns = lo->t_ns;
    out.t_end_ns = hi->t_ns;
    ++seq;
    return true;
  }
};

}  // namespace

Eigen::Isometry3d ncltTImuLidar() {
  // NCLT's published Velodyne-to-body transform: x y z (m), roll pitch heading (deg), R = Rz Ry Rx.
  Eigen::Isometry3d T_body_velo = Eigen::Isometry3d::Identity();
  T_body_velo.linear() = (Eigen::AngleAxisd(-90.703 * kDegToRad, Eigen::Vector3d::UnitZ()) *
                          Eigen::AngleAxisd(0.166 * kDegToRad, Eigen::Vector3d::UnitY()) *
                          Eigen::AngleAxisd(0.807 * kDegToRad, Eigen::Vector3d::UnitX()))
                             .toRotationMatrix();
  T_body_velo.translation() = Eigen::Vector3d(0.002, -0.004, -0.957);
  Eigen::Isometry3d F = Eigen::Isometry3d::Identity();
  F.linear() = flipYZ();
  return F * T_body_velo;  // IMU frame = the body frame turned to REP-103 (MS25 assumed at the body origin)
}

Dataset openNcltDataset(const fs::path& dir, std::optional<double> cut_azimuth_deg) {
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + ": not a folder (an NCLT session folder)");
  Dataset ds;
  ds.format = "nclt";
  ds.dir = dir;
  ds.lidar_model = velodyne::Model::HDL32E;
  ds.lidar_rpm = kRpm;
  ds.T_imu_lidar = ncltTImuLidar();
  // The Segway has no fixed rear axle: take the body origin on the ground (z down 0 in the body frame is
  // unknown, so the wheel frame is the IMU frame; only the lever arm's rotation part matters for speeds).
  ds.T_imu_wheel = Eigen::Isometry3d::Identity();
  ds.T_imu_vehicle = Eigen::Isometry3d::Identity();  // the ground truth is of the body frame, the MS25's

  const fs::path ms25 = need(dir / "sensors" / "ms25.csv", "MS25 IMU");
  for (const nclt::Ms25Sample& m : nclt::readMs25(ms25)) {
    ImuSample s;
    s.t_ns = 1000 * m.utime_us;
    s.gyro_radps = flipYZ() * m.gyro_radps;
    s.acc_mps2 = flipYZ() * m.acc_mps2;
    ds.imu.push_back(s);
  }
  if (ds.imu.size() < 2) throw std::runtime_error(ms25.string() + ": fewer than two IMU samples");
  std::vector<int64_t> t;
  for (const ImuSample& s : ds.imu) t.push_back(s.t_ns);
  ds.imu_rate_hz = medianRateHz(t, 50.0);
  // MicroStrain 3DM-GX3-45 datasheet order of magnitude; walks as usually tuned.
  ds.gyro_noise_density = 5e-4;
  ds.acc_noise_density = 1e-3;
  ds.gyro_bias_random_walk = 2e-5;
  ds.acc_bias_random_walk = 3e-4;

  const fs::path wheels = need(dir / "sensors" / "wheels.csv", "wheel speeds");
  ds.wheel = nclt::readWheels(wheels);
  t.clear();
  for (const WheelSample& w : ds.wheel) t.push_back(w.t_ns);
  ds.wheel_rate_hz = medianRateHz(t, 50.0);
  ds.diameter_left_m = ds.diameter_right_m = 0.5;  // not used: the file holds speeds (manifest needs > 0)
  ds.track_width_m = 0.57;                         // Segway RMP wheel track (approximate, docs/import.md)

  std::vector<fs::path> gts;
  if (fs::is_directory(dir / "ground_truth"))
    for (const auto& e : fs::directory_iterator(dir / "ground_truth"))
      if (e.path().filename().string().rfind("groundtruth_", 0) == 0 && e.path().extension() == ".csv")
        gts.push_back(e.path());
  std::sort(gts.begin(), gts.end());
  if (!gts.empty()) {
    const nclt::GroundTruth gt = nclt::readGroundTruth(gts.front());
    ds.ground_truth_source = gts.front().string();
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < gt.poses.size(); ++i) {
      // Both sides to REP-103: world x north, y west, z up; IMU = body x forward, y left, z up.
      const Eigen::Vector3d p = flipYZ() * gt.poses[i].xyz_m;
      const Eigen::Matrix3d R = flipYZ() * gt.poses[i].rotation().toRotationMatrix() * flipYZ();
      if (i == 0) origin = p;
      ds.ground_truth.push_back(
          {1e-6 * static_cast<double>(gt.poses[i].utime_us), p - origin, Eigen::Quaterniond(R).normalized()});
    }
  }

  if (const auto hits = findLidar(dir, "velodyne_hits.bin")) {
    auto src = std::make_shared<HitsSweeps>(*hits, cut_azimuth_deg.value_or(0.0));
    ds.next_sweep = [src](Sweep& out) { return src->next(out); };
  } else if (const auto sync = findLidar(dir, "velodyne_sync")) {
    auto files = std::make_shared<std::vector<fs::path>>();
    for (const auto& e : fs::directory_iterator(*sync))
      if (e.path().extension() == ".bin") files->push_back(e.path());
    std::sort(files->begin(), files->end());
    ds.sweep_count = files->size();
    auto next = std::make_shared<std::size_t>(0);
    // velodyne_sync stamps a rotation once (its end): spread it back over 100 ms by azimuth from the first hit.
    ds.next_sweep = [files, next](Sweep& out) {
      if (*next >= files->size()) return false;
      out = nclt::readVelodyneSync((*files)[*next]);
      out.seq = (*next)++;
      if (out.points.empty()) return true;
      const double ref = clockwiseAzimuthDeg(out.points.front());
      const double ns_per_deg = 60e9 / (kRpm * 360.0);
      for (Point& p : out.points) {
        double a = clockwiseAzimuthDeg(p) - ref;
        if (a < 0.0) a += 360.0;
        p.t_ns = out.t_end_ns - static_cast<int64_t>(std::llround((360.0 - a) * ns_per_deg));
      }
      out.t_begin_ns = out.t_end_ns - static_cast<int64_t>(std::llround(360.0 * ns_per_deg));
      return true;
    };
  } else {
    throw std::runtime_error(
        dir.string() + ": no velodyne_hits.bin or velodyne_sync/ (looked in the folder and velodyne_data/*/)");
  }
  return ds;
}

}  // namespace liwo::import
