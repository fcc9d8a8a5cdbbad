// Config loading: a small reader walks the YAML tree once, filling the structs and collecting every error with
// its dotted key, so one run of --check-config reports all problems, not just the first.
#include <arpa/inet.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <liwo/daemon/config.hpp>
#include <set>
#include <sstream>

#include "config_dbc_scan.hpp"
#include "config_estimator.hpp"

namespace liwo::daemon {
namespace {

size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string joinNames(const std::vector<std::string_view>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + std::string(n);
  return out;
}

std::string fmtNum(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Walks one YAML tree; every read reports problems under its full dotted key.
class Reader {
 public:
  Reader(std::vector<ConfigError>& errors, std::filesystem::path base_dir)
      : errors_(errors), base_dir_(std::move(base_dir)) {}

  void error(const std::string& key, std::string problem) { errors_.push_back({key, std::move(problem)}); }
  void readEstimator(const YAML::Node& root, Config& c) { readEstimatorSection(root, c, errors_); }

  static std::string join(const std::string& parent, std::string_view name) {
    return parent.empty() ? std::string(name) : parent + "." + std::string(name);
  }

  // A map whose keys must all be in `allowed`; duplicates and unknown keys are errors (with a hint).
  bool checkMap(const YAML::Node& node, const std::string& key, const std::vector<std::string_view>& allowed) {
    if (!node.IsDefined() || !node.IsMap()) {
      error(key, "must be a mapping of keys to values");
      return false;
    }
    std::set<std::string> seen;
    for (const auto& kv : node) {
      if (!kv.first.IsScalar()) {
        error(key, "keys must be plain names");
        continue;
      }
      const std::string name = kv.first.Scalar();
      if (!seen.insert(name).second) error(join(key, name), "duplicate key");
      if (std::find(allowed.begin(), allowed.end(), name) != allowed.end()) continue;
      std::string_view best;
      size_t best_d = 3;
      for (const auto& a : allowed) {
        const bool prefix =
            name.size() >= 3 && (a.substr(0, name.size()) == name || name.substr(0, a.size()) == a);
        const size_t d = prefix ? 1 : editDistance(name, a);
        if (d < best_d) best_d = d, best = a;
      }
      error(join(key, name), best.empty() ? "unknown key (allowed here: " + joinNames(allowed) + ")"
                                          : "unknown key (did you mean '" + std::string(best) + "'?)");
    }
    return true;
  }

  // Child node; an absent required key is an error.
  YAML::Node child(const YAML::Node& map, const std::string& key, std::string_view name, bool required) {
    if (!map.IsDefined() || !map.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    YAML::Node c = map[std::string(name)];
    if (!c.IsDefined() && required) error(join(key, name), "missing (required)");
    return c;
  }

  bool readInt(const YAML::Node& map, const std::string& key, std::string_view name, long long lo, long long hi,
               long long& out, bool required = false) {
    const YAML::Node n = child(map, key, name, required);
    if (!n.IsDefined()) return false;
    long long v = 0;
    if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v)) {
      error(join(key, name), "must be an integer, got '" + describe(n) + "'");
      return false;
    }
    if (v < lo || v > hi) {
      error(join(key, name),
            "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(v));
      return false;
    }
    out = v;
    return true;
  }

  template <class T>
  void readIntAs(const YAML::Node& map, const std::string& key, std::string_view name, long long lo, long long hi,
                 T& out, bool required = false) {
    long long v = 0;
    if (readInt(map, key, name, lo, hi, v, required)) out = static_cast<T>(v);
  }

  bool readDouble(const YAML::Node& map, const std::string& key, std::string_view name, double lo, double hi,
                  double& out, bool required = false, bool lo_open = false) {
    const YAML::Node n = child(map, key, name, required);
    if (!n.IsDefined()) return false;
    return decodeDouble(n, join(key, name), lo, hi, out, lo_open);
  }

  bool decodeDouble(const YAML::Node& n, const std::string& full_key, double lo, double hi, double& out,
                    bool lo_open = false) {
    double v = 0.0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
      error(full_key, "must be a finite number, got '" + describe(n) + "'");
      return false;
    }
    if (v < lo || v > hi || (lo_open && v == lo)) {
      error(full_key, std::string("must be in ") + (lo_open ? "(" : "[") + fmtNum(lo) + ", " + fmtNum(hi) +
                          "], got " + fmtNum(v));
      return false;
    }
    out = v;
    return true;
  }

  bool readString(const YAML::Node& map, const std::string& key, std::string_view name, std::string& out,
                  bool required = false, bool allow_empty = false) {
    const YAML::Node n = child(map, key, name, required);
    if (!n.IsDefined()) return false;
    if (!n.IsScalar()) {
      error(join(key, name), "must be a string");
      return false;
    }
    if (n.Scalar().empty() && !allow_empty) {
      error(join(key, name), "must not be empty");
      return false;
    }
    out = n.Scalar();
    return true;
  }

  void readBool(const YAML::Node& map, const std::string& key, std::string_view name, bool& out) {
    const YAML::Node n = child(map, key, name, false);
    if (!n.IsDefined()) return;
    bool v = false;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) {
      error(join(key, name), "must be true or false, got '" + describe(n) + "'");
      return;
    }
    out = v;
  }

  template <class E>
  void readEnum(const YAML::Node& map, const std::string& key, std::string_view name,
                const std::vector<std::pair<std::string_view, E>>& choices, E& out, bool required = false) {
    std::string s;
    if (!readString(map, key, name, s, required)) return;
    for (const auto& [text, value] : choices) {
      if (s == text) {
        out = value;
        return;
      }
    }
    std::vector<std::string_view> names;
    for (const auto& c : choices) names.push_back(c.first);
    error(join(key, name), "must be one of " + joinNames(names) + ", got '" + s + "'");
  }

  void readIpv4(const YAML::Node& map, const std::string& key, std::string_view name, std::string& out) {
    std::string s;
    if (!readString(map, key, name, s)) return;
    in_addr addr{};
    if (inet_pton(AF_INET, s.c_str(), &addr) != 1) {
      error(join(key, name), "must be an IPv4 address like 192.168.1.201, got '" + s + "'");
      return;
    }
    out = s;
  }

  // A path resolved against the config file's folder.
  bool readPath(const YAML::Node& map, const std::string& key, std::string_view name, std::filesystem::path& out,
                bool required) {
    std::string s;
    if (!readString(map, key, name, s, required)) return false;
    const std::filesystem::path p(s);
    out = p.is_absolute() ? p : base_dir_ / p;
    return true;
  }

  // A fixed-length list of finite numbers.
  bool readVector(const YAML::Node& n, const std::string& full_key, size_t len, double lo, double hi,
                  std::vector<double>& out) {
    if (!n.IsDefined() || !n.IsSequence() || n.size() != len) {
      error(full_key, "must be a list of " + std::to_string(len) + " numbers");
      return false;
    }
    out.assign(len, 0.0);
    bool ok = true;
    for (size_t i = 0; i < len; ++i)
      ok = decodeDouble(n[i], full_key + "[" + std::to_string(i) + "]", lo, hi, out[i]) && ok;
    return ok;
  }

  static std::string describe(const YAML::Node& n) {
    if (!n.IsDefined()) return "nothing";
    if (n.IsScalar()) return n.Scalar().substr(0, 40);
    if (n.IsSequence()) return "a list";
    if (n.IsMap()) return "a mapping";
    return "null";
  }

 private:
  std::vector<ConfigError>& errors_;
  std::filesystem::path base_dir_;
};

// A per-sensor clock offset; more than a minute is a unit mistake (seconds or microseconds given as ns?).
void readTimeOffset(Reader& r, const YAML::Node& n, const std::string& key, int64_t& out) {
  constexpr long long kMaxNs = 60'000'000'000LL;
  r.readIntAs(n, key, "time_offset_ns", -kMaxNs, kMaxNs, out);
}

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

void readSignal(Reader& r, const YAML::Node& map, const std::string& key, std::string_view name, WheelSignal& s) {
  const YAML::Node n = r.child(map, key, name, true);
  if (!n.IsDefined()) return;
  const std::string k = Reader::join(key, name);
  if (!r.checkMap(n, k, {"message", "signal"})) return;
  r.readString(n, k, "message", s.message, true);
  r.readString(n, k, "signal", s.signal, true);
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

void readTopic(Reader& r, const YAML::Node& n, const std::string& key, std::string_view name, std::string& out) {
  std::string s;
  if (!r.readString(n, key, name, s)) return;
  const bool chars_ok = std::all_of(s.begin(), s.end(), [](char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) != 0 || ch == '_' || ch == '/';
  });
  if (!chars_ok || s.front() == '/' || s.back() == '/' || s.find("//") != std::string::npos)
    r.error(Reader::join(key, name),
            "must be like rt/liwo/odometry (letters, digits, '_', single '/'), got '" + s + "'");
  else
    out = s;
}

void readDds(Reader& r, const YAML::Node& n, const std::string& key, DdsConfig& c) {
  if (!r.checkMap(n, key,
                  {"domain", "odometry_topic", "pose_topic", "status_topic", "frame_id", "output_frame",
                   "child_frame_id"}))
    return;
  r.readIntAs(n, key, "domain", 0, 230, c.domain);
  readTopic(r, n, key, "odometry_topic", c.odometry_topic);
  readTopic(r, n, key, "pose_topic", c.pose_topic);
  readTopic(r, n, key, "status_topic", c.status_topic);
  r.readString(n, key, "frame_id", c.frame_id);
  std::string frame(outputFrameName(c.output_frame));
  r.readString(n, key, "output_frame", frame);
  if (const auto f = parseOutputFrame(frame)) {
    c.output_frame = *f;
    c.child_frame_id = std::string(rosFrameId(*f));
  } else {
    r.error(key + ".output_frame", "must be vehicle, imu or lidar, got '" + frame + "'");
  }
  r.readString(n, key, "child_frame_id", c.child_frame_id);
  if (c.odometry_topic == c.pose_topic || c.odometry_topic == c.status_topic || c.pose_topic == c.status_topic)
    r.error(key, "odometry_topic, pose_topic and status_topic must be different");
}

void readThreads(Reader& r, const YAML::Node& n, const std::string& key, ThreadsConfig& c) {
  std::vector<std::string_view> allowed(kThreadNames.begin(), kThreadNames.end());
  allowed.push_back("lock_memory");
  if (!r.checkMap(n, key, allowed)) return;
  r.readBool(n, key, "lock_memory", c.lock_memory);
  const long ncpu = std::max(1L, sysconf(_SC_NPROCESSORS_CONF));
  for (const auto& name : kThreadNames) {
    const YAML::Node t = n[std::string(name)];
    if (!t.IsDefined()) continue;
    const std::string tk = Reader::join(key, name);
    if (!r.checkMap(t, tk, {"priority", "cpus"})) continue;
    ThreadConfig tc;
    r.readIntAs(t, tk, "priority", 0, 99, tc.priority);
    if (const YAML::Node cpus = t["cpus"]; cpus.IsDefined()) {
      std::vector<YAML::Node> items;
      if (cpus.IsSequence())
        for (const auto& i : cpus) items.push_back(i);
      else
        items.push_back(cpus);
      for (size_t i = 0; i < items.size(); ++i) {
        long long cpu = 0;
        const std::string ck = tk + ".cpus" + (cpus.IsSequence() ? "[" + std::to_string(i) + "]" : "");
        if (!items[i].IsScalar() || !YAML::convert<long long>::decode(items[i], cpu))
          r.error(ck, "must be a CPU number, got '" + Reader::describe(items[i]) + "'");
        else if (cpu < 0 || cpu >= ncpu)
          r.error(ck, "CPU " + std::to_string(cpu) + " does not exist here (CPUs 0.." + std::to_string(ncpu - 1) +
                          ")");
        else
          tc.cpus.push_back(static_cast<int>(cpu));
      }
    }
    c.by_name[std::string(name)] = tc;
  }
}

void readLogging(Reader& r, const YAML::Node& n, const std::string& key, LoggingConfig& c) {
  if (!r.checkMap(n, key, {"level", "latency_csv"})) return;
  std::string level;
  if (r.readString(n, key, "level", level)) {
    static const std::vector<std::string_view> levels = {"trace", "debug",    "info", "warn",
                                                         "error", "critical", "off"};
    if (std::find(levels.begin(), levels.end(), level) == levels.end())
      r.error(key + ".level", "must be one of " + joinNames(levels) + ", got '" + level + "'");
    else
      c.level = level;
  }
  std::filesystem::path csv;
  if (r.readPath(n, key, "latency_csv", csv, false)) {
    std::error_code ec;
    const auto dir = csv.parent_path();
    if (!std::filesystem::is_directory(dir, ec))
      r.error(key + ".latency_csv", "folder does not exist: " + dir.string());
    else if (std::filesystem::is_directory(csv, ec))
      r.error(key + ".latency_csv", "is a folder, expected a file path");
    else
      c.latency_csv = csv;
  }
}

void readRoot(Reader& r, const YAML::Node& root, Config& c) {
  if (!r.checkMap(root, "",
                  {"mode", "deadline_ms", "sensors", "extrinsics", "noise", "sync", "estimator", "dds", "threads",
                   "logging"}))
    return;
  r.readEnum<Mode>(root, "", "mode", {{"lidar", Mode::kLidar}, {"lio", Mode::kLio}, {"liwo", Mode::kLiwo}}, c.mode,
                   true);
  r.readIntAs(root, "", "deadline_ms", 1, 1000, c.deadline_ms);
  const YAML::Node sensors = r.child(root, "", "sensors", true);
  if (sensors.IsDefined() && r.checkMap(sensors, "sensors", {"lidar", "imu", "can"})) {
    if (const auto n = r.child(sensors, "sensors", "lidar", true); n.IsDefined())
      readLidar(r, n, "sensors.lidar", c.lidar);
    if (const auto n = sensors["imu"]; n.IsDefined()) readImu(r, n, "sensors.imu", c.imu);
    if (const auto n = sensors["can"]; n.IsDefined()) readCan(r, n, "sensors.can", c.can);
  }
  const YAML::Node ext = root["extrinsics"];
  if (ext.IsDefined() && r.checkMap(ext, "extrinsics", {"T_imu_lidar", "T_imu_wheel", "T_imu_vehicle"})) {
    if (const auto n = ext["T_imu_lidar"]; n.IsDefined())
      readTransform(r, n, "extrinsics.T_imu_lidar", c.extrinsics.T_imu_lidar);
    if (const auto n = ext["T_imu_wheel"]; n.IsDefined())
      readTransform(r, n, "extrinsics.T_imu_wheel", c.extrinsics.T_imu_wheel);
    if (const auto n = ext["T_imu_vehicle"]; n.IsDefined()) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      readTransform(r, n, "extrinsics.T_imu_vehicle", T);
      c.extrinsics.T_imu_vehicle = T;
    }
  }
  if (const auto n = root["noise"]; n.IsDefined()) readNoise(r, n, "noise", c.noise);
  if (const auto n = root["sync"]; n.IsDefined() && r.checkMap(n, "sync", {"max_wait_ms", "imu_hold_ms"})) {
    r.readIntAs(n, "sync", "max_wait_ms", 0, 1000, c.sync.max_wait_ms);
    r.readDouble(n, "sync", "imu_hold_ms", 0.0, 20.0, c.sync.imu_hold_ms);
    if (c.sync.max_wait_ms >= c.deadline_ms)
      r.error("sync.max_wait_ms", "must be below deadline_ms (" + std::to_string(c.deadline_ms) +
                                      " ms): a sweep waiting that long always misses its deadline");
  }
  if (const auto n = root["dds"]; n.IsDefined()) readDds(r, n, "dds", c.dds);
  if (const auto n = root["threads"]; n.IsDefined()) readThreads(r, n, "threads", c.threads);
  if (const auto n = root["logging"]; n.IsDefined()) readLogging(r, n, "logging", c.logging);

  // Cross-checks: the mode decides which sensors and extrinsics must be present.
  const bool has_root_map = root.IsMap();
  const bool has_ext = has_root_map && ext.IsDefined() && ext.IsMap();
  if (c.mode != Mode::kLidar) {
    if (!c.imu.enabled) r.error("sensors.imu", "missing (required by mode " + std::string(modeName(c.mode)) + ")");
    if (!has_ext || !ext["T_imu_lidar"].IsDefined())
      r.error("extrinsics.T_imu_lidar", "missing (required by mode " + std::string(modeName(c.mode)) + ")");
  }
  if (c.mode == Mode::kLiwo) {
    if (!c.can.enabled) r.error("sensors.can", "missing (required by mode liwo)");
    if (!has_ext || !ext["T_imu_wheel"].IsDefined())
      r.error("extrinsics.T_imu_wheel", "missing (required by mode liwo)");
  }
  if (c.imu.enabled && c.imu.port == c.lidar.port) r.error("sensors.imu.port", "same as sensors.lidar.port");
  // Last: it needs the final mode, extrinsics, noise and deadline.
  r.readEstimator(root, c);
}

}  // namespace

const ThreadConfig& ThreadsConfig::of(std::string_view name) const {
  static const ThreadConfig kDefault;
  const auto it = by_name.find(name);
  return it == by_name.end() ? kDefault : it->second;
}

std::string_view checksumKindName(ChecksumKind kind) {
  return kind == ChecksumKind::kLiwoSum8 ? "liwo_sum8" : "none";
}

std::string_view returnModeName(ReturnMode mode) {
  switch (mode) {
    case ReturnMode::kStrongest:
      return "strongest";
    case ReturnMode::kLast:
      return "last";
    case ReturnMode::kDual:
      return "dual";
  }
  return "?";
}

ConfigResult parseConfig(std::string_view yaml_text, const std::filesystem::path& base_dir) {
  ConfigResult result;
  try {
    const YAML::Node root = YAML::Load(std::string(yaml_text));
    Reader reader(result.errors, base_dir);
    if (!root.IsDefined() || root.IsNull())
      result.errors.push_back({"", "the file is empty"});
    else
      readRoot(reader, root, result.config);
  } catch (const YAML::Exception& e) {
    const std::string where = e.mark.is_null() ? std::string()
                                               : " at line " + std::to_string(e.mark.line + 1) + ", column " +
                                                     std::to_string(e.mark.column + 1);
    result.errors.push_back({"", "YAML syntax error" + where + ": " + e.msg});
  } catch (const std::exception& e) {
    result.errors.push_back({"", std::string("cannot parse: ") + e.what()});
  }
  return result;
}

ConfigResult loadConfig(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    ConfigResult r;
    r.errors.push_back({"", "cannot read config file " + file.string()});
    return r;
  }
  std::ostringstream text;
  text << in.rdbuf();
  return parseConfig(text.str(), file.parent_path().empty() ? std::filesystem::path(".") : file.parent_path());
}

}  // namespace liwo::daemon
