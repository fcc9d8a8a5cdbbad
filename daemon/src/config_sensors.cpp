// liwod's config: the sensor sections (sensors.lidar, sensors.imu, sensors.can with its DBC cross-check),
// the extrinsics and the noise section.
#include <fstream>

#include "config_dbc_scan.hpp"
#include "config_reader.hpp"

namespace liwo::daemon::config_detail {
namespace {

// A per-sensor clock offset; more than a minute is a unit mistake (seconds or microseconds given as ns?).
void readTimeOffset(Reader& r, const YAML::Node& n, const std::string& key, int64_t& out) {
  constexpr long long kMaxNs = 60'000'000'000LL;
  r.readIntAs(n, key, "time_offset_ns", -kMaxNs, kMaxNs, out);
}

void readSignal(Reader& r, const YAML::Node& map, const std::string& key, std::string_view name, WheelSignal& s) {
  const YAML::Node n = r.child(map, key, name, true);
  if (!n.IsDefined()) return;
  const std::string k = Reader::join(key, name);
  if (!r.checkMap(n, k, {"message", "signal"})) return;
  r.readString(n, k, "message", s.message, true);
  r.readString(n, k, "signal", s.signal, true);
}

}  // namespace

void readLidar(Reader& r, const YAML::Node& n, const std::string& key, LidarConfig& c) {
  if (!r.checkMap(n, key,
                  {"model", "bind_address", "port", "allowed_source", "return_mode", "cut_azimuth_deg", "slices",
                   "time_offset_ns"}))
    return;
  std::string model;
  if (r.readString(n, key, "model", model, true)) {
    static const std::vector<std::string_view> models = {"VLP-16", "VLP-32C", "HDL-32E"};
    if (std::find(models.begin(), models.end(), model) == models.end())
      r.error(key + ".model", "must be one of " + joinNames(models) + ", got '" + model + "'");
    else
      c.model = model;
  }
  r.readIpv4(n, key, "bind_address", c.bind_address);
  r.readIntAs(n, key, "port", 1, 65535, c.port);
  r.readIpv4(n, key, "allowed_source", c.allowed_source);
  r.readEnum<ReturnMode>(
      n, key, "return_mode",
      {{"strongest", ReturnMode::kStrongest}, {"last", ReturnMode::kLast}, {"dual", ReturnMode::kDual}},
      c.return_mode);
  double cut = c.cut_azimuth_deg;
  if (r.readDouble(n, key, "cut_azimuth_deg", 0.0, 360.0, cut)) {
    if (cut == 360.0)
      r.error(key + ".cut_azimuth_deg", "must be in [0, 360), got 360 (use 0)");
    else
      c.cut_azimuth_deg = cut;
  }
  r.readIntAs(n, key, "slices", 1, 16, c.slices);
  readTimeOffset(r, n, key, c.time_offset_ns);
}

void readImu(Reader& r, const YAML::Node& n, const std::string& key, ImuConfig& c) {
  c.enabled = true;
  if (!r.checkMap(n, key, {"port", "bind_address", "allowed_source", "time_offset_ns"})) return;
  r.readIntAs(n, key, "port", 1, 65535, c.port, true);
  r.readIpv4(n, key, "bind_address", c.bind_address);
  r.readIpv4(n, key, "allowed_source", c.allowed_source);
  readTimeOffset(r, n, key, c.time_offset_ns);
}

void readCan(Reader& r, const YAML::Node& n, const std::string& key, CanConfig& c) {
  c.enabled = true;
  if (!r.checkMap(n, key, {"iface", "dbc", "time_offset_ns", "wheel"})) return;
  readTimeOffset(r, n, key, c.time_offset_ns);
  if (r.readString(n, key, "iface", c.iface) && c.iface.size() >= 16)
    r.error(key + ".iface", "interface names are at most 15 characters");
  if (r.readPath(n, key, "dbc", c.dbc, true)) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(c.dbc, ec))
      r.error(key + ".dbc", "file not found: " + c.dbc.string());
    else if (!std::ifstream(c.dbc).good())
      r.error(key + ".dbc", "file not readable: " + c.dbc.string());
  }
  const YAML::Node w = r.child(n, key, "wheel", true);
  if (!w.IsDefined()) return;
  const std::string wk = key + ".wheel";
  if (!r.checkMap(w, wk,
                  {"kind", "left", "right", "counter", "checksum", "checksum_kind", "ticks_per_rev",
                   "diameter_left_m", "diameter_right_m", "track_width_m"}))
    return;
  r.readEnum<WheelKind>(w, wk, "kind", {{"pulse", WheelKind::kPulse}, {"speed", WheelKind::kSpeed}}, c.kind, true);
  readSignal(r, w, wk, "left", c.left);
  readSignal(r, w, wk, "right", c.right);
  r.readString(w, wk, "counter", c.counter);
  r.readString(w, wk, "checksum", c.checksum);
  r.readEnum<ChecksumKind>(w, wk, "checksum_kind",
                           {{"none", ChecksumKind::kNone}, {"liwo_sum8", ChecksumKind::kLiwoSum8}},
                           c.checksum_kind);
  if (c.checksum_kind != ChecksumKind::kNone && c.checksum.empty() && w["checksum_kind"].IsDefined())
    r.error(wk + ".checksum_kind", "needs a checksum signal (sensors.can.wheel.checksum)");
  if (c.kind == WheelKind::kPulse)
    r.readDouble(w, wk, "ticks_per_rev", 1.0, 100000.0, c.ticks_per_rev, true);
  else if (w["ticks_per_rev"].IsDefined())
    r.error(wk + ".ticks_per_rev", "only meaningful with kind: pulse");
  r.readDouble(w, wk, "diameter_left_m", 0.1, 3.0, c.diameter_left_m, true);
  r.readDouble(w, wk, "diameter_right_m", 0.1, 3.0, c.diameter_right_m, true);
  r.readDouble(w, wk, "track_width_m", 0.2, 5.0, c.track_width_m, true);
  // The mapped signals must exist in the DBC, or the wheel input would stay silent forever.
  if (!c.dbc.empty() && std::filesystem::is_regular_file(c.dbc)) {
    std::ifstream in(c.dbc);
    const DbcNames names = scanDbcNames(in);
    for (const auto& [side, s] :
         {std::pair<const char*, const WheelSignal*>{"left", &c.left}, {"right", &c.right}}) {
      if (s->message.empty() || s->signal.empty()) continue;
      const std::string sk = wk + "." + side;
      const auto it = names.find(s->message);
      if (it == names.end())
        r.error(sk + ".message", "message '" + s->message + "' not in " + c.dbc.filename().string());
      else if (it->second.count(s->signal) == 0)
        r.error(sk + ".signal", "signal '" + s->signal + "' not in message '" + s->message + "'");
    }
    // Counter and checksum travel in the left wheel's message.
    const auto left = names.find(c.left.message);
    for (const auto& [name, sig] :
         {std::pair<const char*, const std::string*>{"counter", &c.counter}, {"checksum", &c.checksum}}) {
      if (sig->empty() || left == names.end()) continue;
      if (left->second.count(*sig) == 0)
        r.error(wk + "." + name, "signal '" + *sig + "' not in message '" + c.left.message + "'");
    }
  }
}

void readTransform(Reader& r, const YAML::Node& n, const std::string& key, Eigen::Isometry3d& T) {
  if (!r.checkMap(n, key, {"xyz", "rpy_deg", "quat_xyzw"})) return;
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  bool ok = true;
  std::vector<double> v;
  if (r.child(n, key, "xyz", true).IsDefined()) {
    if (r.readVector(n["xyz"], key + ".xyz", 3, -10.0, 10.0, v))
      out.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    else
      ok = false;
  }
  const bool has_rpy = n["rpy_deg"].IsDefined(), has_quat = n["quat_xyzw"].IsDefined();
  if (has_rpy == has_quat) {
    r.error(key, "give exactly one rotation: rpy_deg [roll, pitch, yaw] or quat_xyzw [x, y, z, w]");
    return;
  }
  if (has_rpy) {
    if (!r.readVector(n["rpy_deg"], key + ".rpy_deg", 3, -360.0, 360.0, v)) return;
    const double k = M_PI / 180.0;  // R = Rz(yaw) Ry(pitch) Rx(roll), REP-103 fixed-axis roll-pitch-yaw
    out.linear() = (Eigen::AngleAxisd(v[2] * k, Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(v[1] * k, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(v[0] * k, Eigen::Vector3d::UnitX()))
                       .toRotationMatrix();
  } else {
    if (!r.readVector(n["quat_xyzw"], key + ".quat_xyzw", 4, -1.01, 1.01, v)) return;
    Eigen::Quaterniond q(v[3], v[0], v[1], v[2]);
    if (std::abs(q.norm() - 1.0) > 1e-3) {
      r.error(key + ".quat_xyzw", "must be a unit quaternion, norm is " + fmtNum(q.norm()));
      return;
    }
    out.linear() = q.normalized().toRotationMatrix();
  }
  if (ok) T = out;
}

void readNoise(Reader& r, const YAML::Node& n, const std::string& key, NoiseConfig& c) {
  if (!r.checkMap(n, key,
                  {"acc_noise_density", "gyro_noise_density", "acc_bias_random_walk", "gyro_bias_random_walk",
                   "wheel_speed_noise_mps", "lidar_point_noise_m"}))
    return;
  r.readDouble(n, key, "acc_noise_density", 0.0, 10.0, c.acc_noise_density, false, true);
  r.readDouble(n, key, "gyro_noise_density", 0.0, 1.0, c.gyro_noise_density, false, true);
  r.readDouble(n, key, "acc_bias_random_walk", 0.0, 10.0, c.acc_bias_random_walk, false, true);
  r.readDouble(n, key, "gyro_bias_random_walk", 0.0, 1.0, c.gyro_bias_random_walk, false, true);
  r.readDouble(n, key, "wheel_speed_noise_mps", 0.0, 10.0, c.wheel_speed_noise_mps, false, true);
  r.readDouble(n, key, "lidar_point_noise_m", 0.0, 5.0, c.lidar_point_noise_m, false, true);
}

}  // namespace liwo::daemon::config_detail
