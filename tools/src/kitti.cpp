#include "liwo/tools/kitti.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace liwo::tools {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = 3.14159265358979323846;

[[noreturn]] void fail(const fs::path& file, std::size_t line, const std::string& what) {
  throw std::runtime_error(file.string() + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " + what);
}

// Parses exactly 12 finite numbers of a 3x4 row-major matrix into an isometry (rotation re-orthonormalised).
Eigen::Isometry3d parse3x4(std::istringstream& is, const fs::path& file, std::size_t line) {
  double v[12];
  for (double& x : v) {
    if (!(is >> x) || !std::isfinite(x)) fail(file, line, "expected 12 finite numbers of a 3x4 matrix");
  }
  std::string extra;
  if (is >> extra) fail(file, line, "more than 12 numbers");
  Eigen::Matrix3d R;
  R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(R).normalized().toRotationMatrix();
  T.translation() << v[3], v[7], v[11];
  return T;
}

}  // namespace

bool isKittiSequence(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir / "velodyne", ec)) return false;
  for (const auto& e : fs::directory_iterator(dir / "velodyne", ec)) {
    if (e.path().extension() == ".bin") return true;
  }
  return false;
}

std::vector<Eigen::Isometry3d> kittiPosesToVelodyne(const std::vector<Eigen::Isometry3d>& cam_poses,
                                                    const Eigen::Isometry3d& T_cam_velo) {
  std::vector<Eigen::Isometry3d> out;
  out.reserve(cam_poses.size());
  const Eigen::Isometry3d inv = T_cam_velo.inverse();
  for (const auto& P : cam_poses) out.push_back(inv * P * T_cam_velo);
  return out;
}

KittiSequence openKitti(const fs::path& dir) {
  KittiSequence seq;
  seq.dir = dir;
  if (!isKittiSequence(dir)) fail(dir, 0, "not a KITTI sequence (no velodyne/*.bin)");
  for (const auto& e : fs::directory_iterator(dir / "velodyne")) {
    if (e.path().extension() == ".bin") seq.scans.push_back(e.path());
  }
  std::sort(seq.scans.begin(), seq.scans.end());

  const fs::path times = dir / "times.txt";
  if (fs::exists(times)) {
    std::ifstream f(times);
    std::string line;
    std::size_t n = 0;
    while (std::getline(f, line)) {
      ++n;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      std::istringstream is(line);
      double t = 0;
      if (!(is >> t) || !std::isfinite(t) || t < 0 || t > 1e9) fail(times, n, "expected a time in seconds");
      const auto t_ns = static_cast<int64_t>(std::llround(t * 1e9));
      if (!seq.t_ns.empty() && t_ns <= seq.t_ns.back()) fail(times, n, "times must increase");
      seq.t_ns.push_back(t_ns);
    }
    if (seq.t_ns.size() < seq.scans.size()) fail(times, 0, "fewer times than scans");
    seq.t_ns.resize(seq.scans.size());
  } else {
    for (std::size_t k = 0; k < seq.scans.size(); ++k) seq.t_ns.push_back(static_cast<int64_t>(k) * kKittiSweepNs);
  }

  const fs::path calib = dir / "calib.txt";
  if (fs::exists(calib)) {
    std::ifstream f(calib);
    std::string line;
    std::size_t n = 0;
    while (std::getline(f, line)) {
      ++n;
      if (line.rfind("Tr:", 0) != 0) continue;
      std::istringstream is(line.substr(3));
      seq.T_cam_velo = parse3x4(is, calib, n);
      seq.has_calib = true;
    }
    if (!seq.has_calib) fail(calib, 0, "no 'Tr:' line");
  }

  const fs::path poses = dir / "poses.txt";
  if (fs::exists(poses)) {
    std::ifstream f(poses);
    std::string line;
    std::size_t n = 0;
    std::vector<Eigen::Isometry3d> cam;
    while (std::getline(f, line)) {
      ++n;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      std::istringstream is(line);
      cam.push_back(parse3x4(is, poses, n));
    }
    if (cam.size() < seq.scans.size()) fail(poses, 0, "fewer poses than scans");
    cam.resize(seq.scans.size());
    seq.gt_velo = kittiPosesToVelodyne(cam, seq.T_cam_velo);
  }
  return seq;
}

Sweep readKittiScan(const fs::path& bin, int64_t t_end_ns, uint64_t seq) {
  std::ifstream f(bin, std::ios::binary | std::ios::ate);
  if (!f) fail(bin, 0, "cannot open");
  const std::streamoff size = f.tellg();
  if (size < 0 || size % 16 != 0) fail(bin, 0, "size is not a multiple of 16 bytes (float32 x y z r)");
  std::vector<float> raw(static_cast<std::size_t>(size) / sizeof(float));
  f.seekg(0);
  if (!f.read(reinterpret_cast<char*>(raw.data()), size)) fail(bin, 0, "short read");
  Sweep s;
  s.seq = seq;
  s.t_end_ns = t_end_ns;
  s.t_begin_ns = t_end_ns - kKittiSweepNs;
  s.points.resize(raw.size() / 4);
  uint16_t ring = 0;
  double prev_az = 0.0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    Point& p = s.points[i];
    p.x = raw[4 * i];
    p.y = raw[4 * i + 1];
    p.z = raw[4 * i + 2];
    p.intensity = raw[4 * i + 3];
    p.t_ns = t_end_ns;
    // Each laser's ring runs counter-clockwise from straight ahead; a wrap from the last quadrant back to the
    // first starts the next laser (gaps of a few degrees from missing returns do not).
    const double az = std::atan2(static_cast<double>(p.y), static_cast<double>(p.x));
    const double az_ccw = az < 0.0 ? az + 2.0 * kPi : az;
    if (i > 0 && prev_az > 1.5 * kPi && az_ccw < 0.5 * kPi) ++ring;
    prev_az = az_ccw;
    p.ring = ring;
  }
  return s;
}

}  // namespace liwo::tools
