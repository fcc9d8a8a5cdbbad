#include "liwo/tools/kaist.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <vector>

#include "liwo/tools/line_parser.hpp"

namespace liwo::kaist {

namespace {

using text::Line;
using text::ParseError;

constexpr double kFiringSpreadDeg = 5.0;             // points of one firing lie within this of each other
constexpr std::size_t kMinFiringOrderPoints = 1000;  // fewer points cannot show a rotation

double wrap360Deg(double deg) {
  deg = std::fmod(deg, 360.0);
  return deg < 0.0 ? deg + 360.0 : deg;
}
double wrap180Deg(double deg) {
  deg = wrap360Deg(deg);
  return deg >= 180.0 ? deg - 360.0 : deg;
}

int64_t intField(const std::string& name, const Line& line, std::size_t k) {
  int64_t v = 0;
  if (k >= line.fields.size() || !text::parseInt64(line.fields[k], v))
    throw ParseError(name, line.number,
                     fmt::format("column {}: not an integer: '{}'", k + 1,
                                 k < line.fields.size() ? std::string(line.fields[k].substr(0, 40)) : ""));
  return v;
}

// A stamp in ns: non-negative, so that differences of ordered stamps cannot overflow.
int64_t stampField(const std::string& name, const Line& line) {
  const int64_t t = intField(name, line, 0);
  if (t < 0) throw ParseError(name, line.number, fmt::format("negative stamp {}", t));
  return t;
}

void requireFields(const std::string& name, const Line& line, std::size_t n, std::string_view what) {
  if (line.fields.size() != n)
    throw ParseError(name, line.number,
                     fmt::format("expected {} fields ({}), got {}", n, what, line.fields.size()));
}

// Stamps may repeat (several messages per tick) but never go back.
void requireNotBefore(const std::string& name, const Line& line, int64_t t_ns, int64_t prev_ns, bool have_prev) {
  if (have_prev && t_ns < prev_ns)
    throw ParseError(name, line.number, fmt::format("stamp {} is before the previous stamp {}", t_ns, prev_ns));
}

// A 3x3 matrix that must be a rotation; returned re-orthonormalised (files carry 6 significant digits).
Eigen::Matrix3d checkedRotation(const Eigen::Matrix3d& R, const std::string& name, std::size_t line) {
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0.0)
    throw ParseError(name, line, "R is not a rotation matrix");
  return Eigen::Quaterniond(R).normalized().toRotationMatrix();
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

}  // namespace

std::vector<EncoderSample> parseEncoder(std::string_view text, const std::string& name) {
  std::vector<EncoderSample> out;
  text::forEachDataLine(text, [&](const Line& line) {
    requireFields(name, line, 3, "stamp_ns,left_count,right_count");
    EncoderSample s{stampField(name, line), intField(name, line, 1), intField(name, line, 2)};
    requireNotBefore(name, line, s.t_ns, out.empty() ? 0 : out.back().t_ns, !out.empty());
    out.push_back(s);
  });
  return out;
}

std::vector<EncoderSample> readEncoder(const std::filesystem::path& path) {
  return parseEncoder(text::readFile(path), path.string());
}

EncoderCalibration parseEncoderCalibration(std::string_view text, const std::string& name) {
  EncoderCalibration c;
  struct Key {
    const char* label;
    double* value;
    std::size_t line = 0;
  };
  Key keys[] = {{"encoder resolution", &c.resolution},
                {"encoder left wheel diameter", &c.left_diameter_m},
                {"encoder right wheel diameter", &c.right_diameter_m},
                {"encoder wheel base", &c.wheel_base_m}};
  std::size_t number = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view l = trim(text.substr(pos, end - pos));
    pos = end + 1;
    ++number;
    if (l.empty() || l.front() == '#') continue;
    const std::size_t colon = l.find(':');
    if (colon == std::string_view::npos) continue;  // free text such as "Encoder calibrated parameter"
    const std::string key = lower(trim(l.substr(0, colon)));
    for (Key& k : keys) {
      if (key != k.label) continue;
      double v = 0.0;
      if (!text::parseDouble(trim(l.substr(colon + 1)), v) || !(v > 0.0))
        throw ParseError(name, number, fmt::format("'{}' needs a positive number", k.label));
      *k.value = v;
      k.line = number;
    }
  }
  for (const Key& k : keys)
    if (k.line == 0) throw ParseError(name, 0, fmt::format("missing '{}: <value>'", k.label));
  return c;
}

EncoderCalibration readEncoderCalibration(const std::filesystem::path& path) {
  return parseEncoderCalibration(text::readFile(path), path.string());
}

std::vector<WheelSample> wheelSpeeds(const std::vector<EncoderSample>& enc, const EncoderCalibration& cal) {
  std::vector<WheelSample> out;
  if (!(cal.resolution > 0.0)) return out;
  const double left_m_per_count = M_PI * cal.left_diameter_m / cal.resolution;
  const double right_m_per_count = M_PI * cal.right_diameter_m / cal.resolution;
  for (std::size_t i = 1; i < enc.size(); ++i) {
    const int64_t dt_ns = enc[i].t_ns - enc[i - 1].t_ns;
    if (dt_ns <= 0) continue;
    const double dt_s = static_cast<double>(dt_ns) * 1e-9;
    WheelSample w;
    w.t_ns = enc[i - 1].t_ns + dt_ns / 2;
    // Differences in double: garbage counts near the int64 limits must not overflow.
    const double d_left = static_cast<double>(enc[i].left_count) - static_cast<double>(enc[i - 1].left_count);
    const double d_right = static_cast<double>(enc[i].right_count) - static_cast<double>(enc[i - 1].right_count);
    w.left_mps = d_left * left_m_per_count / dt_s;
    w.right_mps = d_right * right_m_per_count / dt_s;
    w.resolution_mps = std::max(left_m_per_count, right_m_per_count) / dt_s;
    out.push_back(w);
  }
  return out;
}

std::vector<XsensSample> parseXsensImu(std::string_view text, const std::string& name) {
  std::vector<XsensSample> out;
  text::forEachDataLine(text, [&](const Line& line) {
    const std::size_t n = line.fields.size();
    if (n != 8 && n != 17)
      throw ParseError(name, line.number,
                       fmt::format("expected 17 fields (stamp, quaternion, euler, gyro, acc, mag) or 8 (stamp, "
                                   "quaternion, euler), got {}",
                                   n));
    XsensSample s;
    s.t_ns = stampField(name, line);
    requireNotBefore(name, line, s.t_ns, out.empty() ? 0 : out.back().t_ns, !out.empty());
    double v[16];
    text::parseDoubles(name, line, 1, n - 1, v);
    const Eigen::Quaterniond q(v[3], v[0], v[1], v[2]);
    if (!(q.norm() > 1e-6)) throw ParseError(name, line.number, "quaternion has zero norm");
    s.q = q.normalized();
    s.euler = Eigen::Vector3d(v[4], v[5], v[6]);
    if (n == 17) {
      s.has_raw = true;
      s.gyro_radps = Eigen::Vector3d(v[7], v[8], v[9]);
      s.acc_mps2 = Eigen::Vector3d(v[10], v[11], v[12]);
      s.mag = Eigen::Vector3d(v[13], v[14], v[15]);
    }
    out.push_back(s);
  });
  return out;
}

std::vector<XsensSample> readXsensImu(const std::filesystem::path& path) {
  return parseXsensImu(text::readFile(path), path.string());
}

std::vector<ImuSample> toImuSamples(const std::vector<XsensSample>& xs) {
  std::vector<ImuSample> out;
  out.reserve(xs.size());
  for (const auto& x : xs) {
    if (!x.has_raw) continue;
    ImuSample s;
    s.t_ns = x.t_ns;
    s.gyro_radps = x.gyro_radps;
    s.acc_mps2 = x.acc_mps2;
    out.push_back(s);
  }
  return out;
}

std::vector<StampEntry> parseDataStamp(std::string_view text, const std::string& name) {
  std::vector<StampEntry> out;
  text::forEachDataLine(text, [&](const Line& line) {
    requireFields(name, line, 2, "stamp_ns,sensor_name");
    StampEntry e{stampField(name, line), std::string(line.fields[1])};
    if (e.sensor.empty()) throw ParseError(name, line.number, "empty sensor name");
    requireNotBefore(name, line, e.t_ns, out.empty() ? 0 : out.back().t_ns, !out.empty());
    out.push_back(std::move(e));
  });
  return out;
}

std::vector<StampEntry> readDataStamp(const std::filesystem::path& path) {
  return parseDataStamp(text::readFile(path), path.string());
}

Eigen::Isometry3d parseExtrinsic(std::string_view text, const std::string& name) {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  std::size_t r_line = 0, t_line = 0;
  text::forEachDataLine(text, [&](const Line& line) {
    const std::string_view tag = line.fields.front();
    if (tag == "R:") {
      requireFields(name, line, 10, "R: and 9 numbers, row-major");
      double v[9];
      text::parseDoubles(name, line, 1, 9, v);
      R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
      r_line = line.number;
    } else if (tag == "T:") {
      requireFields(name, line, 4, "T: and 3 numbers");
      double v[3];
      text::parseDoubles(name, line, 1, 3, v);
      t = Eigen::Vector3d(v[0], v[1], v[2]);
      t_line = line.number;
    }
  });
  if (r_line == 0) throw ParseError(name, 0, "missing 'R: r11 ... r33' line");
  if (t_line == 0) throw ParseError(name, 0, "missing 'T: x y z' line");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = checkedRotation(R, name, r_line);
  T.translation() = t;
  return T;
}

Eigen::Isometry3d readExtrinsic(const std::filesystem::path& path) {
  return parseExtrinsic(text::readFile(path), path.string());
}

std::vector<GlobalPose> parseGlobalPose(std::string_view text, const std::string& name) {
  std::vector<GlobalPose> out;
  text::forEachDataLine(text, [&](const Line& line) {
    requireFields(name, line, 13, "stamp_ns and a 3x4 matrix, row-major");
    GlobalPose g;
    g.t_ns = stampField(name, line);
    requireNotBefore(name, line, g.t_ns, out.empty() ? 0 : out.back().t_ns, !out.empty());
    double v[12];
    text::parseDoubles(name, line, 1, 12, v);
    Eigen::Matrix3d R;
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    g.T_world_vehicle.linear() = checkedRotation(R, name, line.number);
    g.T_world_vehicle.translation() = Eigen::Vector3d(v[3], v[7], v[11]);
    out.push_back(g);
  });
  return out;
}

std::vector<GlobalPose> readGlobalPose(const std::filesystem::path& path) {
  return parseGlobalPose(text::readFile(path), path.string());
}

eval::Trajectory toTrajectory(const std::vector<GlobalPose>& poses) {
  eval::Trajectory t;
  t.reserve(poses.size());
  for (const auto& g : poses) {
    eval::StampedPose s;
    s.t_s = static_cast<double>(g.t_ns) * 1e-9;
    s.p = g.T_world_vehicle.translation();
    s.q = Eigen::Quaterniond(g.T_world_vehicle.linear()).normalized();
    t.push_back(s);
  }
  return t;
}

Sweep parseVelodyneBin(std::string_view bytes, const std::string& name, int64_t stamp_ns,
                       const VelodyneOptions& opt, VelodyneBinInfo* info) {
  constexpr std::size_t kPointBytes = 16;
  if (bytes.size() % kPointBytes != 0)
    throw ParseError(name, 0,
                     fmt::format("size {} is not a multiple of 16 bytes (float x y z reflectance); the last point "
                                 "starts at byte {}",
                                 bytes.size(), bytes.size() / kPointBytes * kPointBytes));
  if (opt.period_ns <= 0) throw ParseError(name, 0, "sweep period must be positive");
  if (stamp_ns < 0) throw ParseError(name, 0, "negative stamp");
  Sweep sweep;
  sweep.t_end_ns = stamp_ns;
  sweep.t_begin_ns = stamp_ns - opt.period_ns;
  const std::size_t n = bytes.size() / kPointBytes;
  sweep.points.reserve(n);
  std::vector<double> cw_deg;  // clockwise azimuth of each point, [0, 360)
  cw_deg.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    float f[4];
    std::memcpy(f, bytes.data() + i * kPointBytes, sizeof f);  // little-endian host (x86-64, aarch64)
    if (!std::isfinite(f[0]) || !std::isfinite(f[1]) || !std::isfinite(f[2]) || !std::isfinite(f[3])) continue;
    Point p;
    p.x = f[0];
    p.y = f[1];
    p.z = f[2];
    p.intensity = f[3];
    const double horiz = std::hypot(static_cast<double>(p.x), static_cast<double>(p.y));
    const double elev_deg = std::atan2(static_cast<double>(p.z), horiz) * 180.0 / M_PI;
    p.ring = static_cast<uint16_t>(std::clamp<long>(std::lround((elev_deg + 15.0) / 2.0), 0, 15));
    sweep.points.push_back(p);
    cw_deg.push_back(wrap360Deg(-std::atan2(static_cast<double>(p.y), static_cast<double>(p.x)) * 180.0 / M_PI));
  }
  const std::size_t m = sweep.points.size();
  if (m == 0) return sweep;

  // Firing order: the azimuth unwrapped along the file (a running maximum; points a little behind it are the
  // spread of one firing) turns about once, steadily.
  std::vector<double> unwrapped(m);
  double ref = cw_deg[0];
  std::size_t back_steps = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const double d = wrap180Deg(cw_deg[i] - ref);
    unwrapped[i] = ref + d;
    if (d > 0.0) ref = unwrapped[i];
    if (d < -kFiringSpreadDeg) ++back_steps;
  }
  const double turn_deg = ref - cw_deg[0];
  const bool firing_order = m >= kMinFiringOrderPoints && turn_deg > 330.0 && turn_deg < 390.0 &&
                            static_cast<double>(back_steps) < 0.01 * static_cast<double>(m);
  const double ns_per_deg = static_cast<double>(opt.period_ns) / 360.0;
  for (std::size_t i = 0; i < m; ++i) {
    double before_end_deg;  // rotation from this point to the sweep's last point
    if (firing_order) {
      before_end_deg = std::max(0.0, ref - unwrapped[i]);
    } else {
      // Clockwise angle from the first point; up to 1 deg counter-clockwise of it is jitter of the first firing.
      double a = wrap360Deg(cw_deg[i] - cw_deg[0]);
      if (a > 359.0) a = 0.0;
      before_end_deg = 360.0 - a;
    }
    sweep.points[i].t_ns = stamp_ns - static_cast<int64_t>(std::llround(before_end_deg * ns_per_deg));
  }
  if (firing_order)
    for (const Point& p : sweep.points) sweep.t_begin_ns = std::min(sweep.t_begin_ns, p.t_ns);
  if (info != nullptr) {
    info->firing_order = firing_order;
    info->turn_deg = turn_deg;
  }
  return sweep;
}

Sweep readVelodyneBin(const std::filesystem::path& path, const VelodyneOptions& opt, VelodyneBinInfo* info) {
  int64_t stamp_ns = 0;
  if (!text::parseInt64(path.stem().string(), stamp_ns))
    throw ParseError(path.string(), 0, "file name is not <stamp_ns>.bin");
  return parseVelodyneBin(text::readFile(path), path.string(), stamp_ns, opt, info);
}

}  // namespace liwo::kaist
