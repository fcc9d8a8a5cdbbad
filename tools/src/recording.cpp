#include "liwo/tools/recording.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <set>

namespace liwo {
namespace {

// A YAML map with its dotted key path, so every error can say which key is wrong.
struct Node {
  YAML::Node node;
  std::string path;
  std::string file;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw ManifestError(fmt::format("{}: key '{}{}': {}", file, path.empty() ? "" : path + ".", key, what));
  }

  Node child(const std::string& key) const {
    const YAML::Node c = node[key];
    if (!c) fail(key, "missing");
    if (!c.IsMap()) fail(key, "must be a map");
    return {c, path.empty() ? key : path + "." + key, file};
  }

  bool has(const std::string& key) const { return static_cast<bool>(node[key]); }

  template <typename T>
  T get(const std::string& key) const {
    const YAML::Node c = node[key];
    if (!c) fail(key, "missing");
    if (!c.IsScalar()) fail(key, "must be a scalar");
    try {
      return c.as<T>();
    } catch (const YAML::Exception&) {
      fail(key, fmt::format("cannot read '{}' as a {}", c.Scalar(), typeName<T>()));
    }
  }

  template <typename T>
  T get(const std::string& key, const T& fallback) const {
    return has(key) ? get<T>(key) : fallback;
  }

  double positive(const std::string& key) const {
    const double v = get<double>(key);
    if (!(v > 0.0) || !std::isfinite(v)) fail(key, fmt::format("must be > 0, got {}", v));
    return v;
  }

  double nonNegative(const std::string& key) const {
    const double v = get<double>(key);
    if (!(v >= 0.0) || !std::isfinite(v)) fail(key, fmt::format("must be >= 0, got {}", v));
    return v;
  }

  int port(const std::string& key) const {
    const int v = get<int>(key);
    if (v < 1 || v > 65535) fail(key, fmt::format("must be a UDP port 1..65535, got {}", v));
    return v;
  }

  std::string oneOf(const std::string& key, const std::set<std::string>& allowed) const {
    const auto v = get<std::string>(key);
    if (!allowed.contains(v)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(key, fmt::format("'{}' is not one of: {}", v, list));
    }
    return v;
  }

  Eigen::VectorXd vec(const std::string& key, int n) const {
    const YAML::Node c = node[key];
    if (!c) fail(key, "missing");
    if (!c.IsSequence() || static_cast<int>(c.size()) != n)
      fail(key, fmt::format("must be a list of {} numbers", n));
    Eigen::VectorXd v(n);
    for (int i = 0; i < n; ++i) {
      try {
        v[i] = c[i].as<double>();
      } catch (const YAML::Exception&) {
        fail(key, fmt::format("element {} is not a number", i));
      }
      if (!std::isfinite(v[i])) fail(key, fmt::format("element {} is not finite", i));
    }
    return v;
  }

  // {translation: [x, y, z], rotation_xyzw: [qx, qy, qz, qw]}
  Eigen::Isometry3d transform(const std::string& key) const {
    const Node t = child(key);
    const Eigen::Vector3d p = t.vec("translation", 3);
    const Eigen::Vector4d q = t.vec("rotation_xyzw", 4);
    if (std::abs(q.norm() - 1.0) > 1e-6)
      t.fail("rotation_xyzw", fmt::format("not a unit quaternion (norm {})", q.norm()));
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
    T.translation() = p;
    return T;
  }

  template <typename T>
  static const char* typeName() {
    if constexpr (std::is_same_v<T, int> || std::is_same_v<T, int64_t>) return "integer";
    if constexpr (std::is_same_v<T, double>) return "number";
    if constexpr (std::is_same_v<T, bool>) return "bool";
    return "string";
  }
};

// Doubles as their shortest round-trip text ("0.2", not "0.20000000000000001").
std::string num(double v) {
  return fmt::format("{}", v);
}

void emitTransform(YAML::Emitter& out, const char* key, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.rotation());
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "translation" << YAML::Value << YAML::Flow << YAML::BeginSeq << num(T.translation().x())
      << num(T.translation().y()) << num(T.translation().z()) << YAML::EndSeq;
  out << YAML::Key << "rotation_xyzw" << YAML::Value << YAML::Flow << YAML::BeginSeq << num(q.x()) << num(q.y())
      << num(q.z()) << num(q.w()) << YAML::EndSeq;
  out << YAML::EndMap;
}

}  // namespace

std::filesystem::path resolveInRecording(const std::filesystem::path& manifest_path, const std::string& rel) {
  const std::filesystem::path p(rel);
  if (p.is_absolute()) return p;
  return manifest_path.parent_path() / p;
}

RecordingManifest loadManifest(const std::filesystem::path& path_in) {
  const std::filesystem::path path = std::filesystem::is_directory(path_in) ? path_in / "manifest.yaml" : path_in;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::BadFile&) {
    throw ManifestError(fmt::format("{}: cannot open", path.string()));
  } catch (const YAML::Exception& e) {
    throw ManifestError(fmt::format("{}: not valid YAML: {}", path.string(), e.what()));
  }
  if (!root.IsMap()) throw ManifestError(fmt::format("{}: top level must be a map", path.string()));
  const Node top{root, "", path.string()};
  RecordingManifest m;
  if (top.get<std::string>("format") != "liwo-recording") top.fail("format", "must be 'liwo-recording'");
  m.version = top.get<int>("version");
  if (m.version != kRecordingFormatVersion)
    top.fail("version",
             fmt::format("unsupported version {} (this build reads {})", m.version, kRecordingFormatVersion));

  const Node files = top.child("files");
  m.lidar_imu_pcap = files.get<std::string>("lidar_imu");
  m.wheels_log = files.get<std::string>("wheels");

  const Node sensors = top.child("sensors");
  const Node lidar = sensors.child("lidar");
  m.lidar.model = lidar.oneOf("model", {"VLP16", "VLP32C", "HDL32E"});
  m.lidar.return_mode = lidar.oneOf("return_mode", {"strongest", "last", "dual"});
  m.lidar.port = lidar.port("port");
  m.lidar.position_port = lidar.port("position_port");
  m.lidar.rpm = lidar.positive("rpm");
  if (m.lidar.rpm < 300.0 || m.lidar.rpm > 1200.0)
    lidar.fail("rpm", fmt::format("must be 300..1200, got {}", m.lidar.rpm));
  m.lidar.T_imu_lidar = lidar.transform("T_imu_lidar");
  m.lidar.time_offset_ns = lidar.get<int64_t>("time_offset_ns", 0);

  const Node imu = sensors.child("imu");
  m.imu.port = imu.port("port");
  m.imu.rate_hz = imu.positive("rate_hz");
  m.imu.gyro_noise_density = imu.nonNegative("gyro_noise_density");
  m.imu.acc_noise_density = imu.nonNegative("acc_noise_density");
  m.imu.gyro_bias_random_walk = imu.nonNegative("gyro_bias_random_walk");
  m.imu.acc_bias_random_walk = imu.nonNegative("acc_bias_random_walk");
  m.imu.time_offset_ns = imu.get<int64_t>("time_offset_ns", 0);

  const Node wheel = sensors.child("wheel");
  m.wheel.iface = wheel.get<std::string>("iface");
  m.wheel.dbc = wheel.get<std::string>("dbc");
  m.wheel.message = wheel.get<std::string>("message");
  const Node sig = wheel.child("signals");
  m.wheel.signal_left = sig.get<std::string>("left");
  m.wheel.signal_right = sig.get<std::string>("right");
  m.wheel.signal_counter = sig.get<std::string>("counter", "");
  m.wheel.signal_checksum = sig.get<std::string>("checksum", "");
  m.wheel.checksum_kind =
      wheel.has("checksum_kind") ? wheel.oneOf("checksum_kind", {"none", "liwo_sum8"}) : "none";
  m.wheel.kind = wheel.oneOf("kind", {"pulse", "speed"});
  if (m.wheel.kind == "pulse") {
    m.wheel.ticks_per_rev = wheel.get<int>("ticks_per_rev");
    if (m.wheel.ticks_per_rev <= 0) wheel.fail("ticks_per_rev", "must be > 0 for kind 'pulse'");
  } else {
    m.wheel.ticks_per_rev = wheel.get<int>("ticks_per_rev", 0);
  }
  m.wheel.rate_hz = wheel.positive("rate_hz");
  m.wheel.diameter_left_m = wheel.positive("diameter_left_m");
  m.wheel.diameter_right_m = wheel.positive("diameter_right_m");
  m.wheel.track_width_m = wheel.positive("track_width_m");
  m.wheel.T_imu_wheel = wheel.transform("T_imu_wheel");
  m.wheel.time_offset_ns = wheel.get<int64_t>("time_offset_ns", 0);

  if (top.has("vehicle")) m.T_imu_vehicle = top.child("vehicle").transform("T_imu_vehicle");
  m.gravity_mps2 = top.vec("gravity_mps2", 3);
  if (m.gravity_mps2.norm() < 9.7 || m.gravity_mps2.norm() > 9.9)
    top.fail("gravity_mps2", fmt::format("norm {} is not Earth gravity (9.7..9.9)", m.gravity_mps2.norm()));
  if (top.has("ground_truth")) {
    const Node gt = top.child("ground_truth");
    m.ground_truth = gt.get<std::string>("file");
    m.ground_truth_frame = gt.oneOf("frame", {"imu", "vehicle"});
  } else {
    m.ground_truth.clear();
  }
  m.generator = top.get<std::string>("generator", "");
  return m;
}

void saveManifest(const std::filesystem::path& path, const RecordingManifest& m) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "liwo-recording";
  out << YAML::Key << "version" << YAML::Value << m.version;
  out << YAML::Key << "generator" << YAML::Value << m.generator;
  out << YAML::Key << "files" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "lidar_imu" << YAML::Value << m.lidar_imu_pcap;
  out << YAML::Key << "wheels" << YAML::Value << m.wheels_log;
  out << YAML::EndMap;

  out << YAML::Key << "sensors" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "lidar" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "model" << YAML::Value << m.lidar.model;
  out << YAML::Key << "return_mode" << YAML::Value << m.lidar.return_mode;
  out << YAML::Key << "port" << YAML::Value << m.lidar.port;
  out << YAML::Key << "position_port" << YAML::Value << m.lidar.position_port;
  out << YAML::Key << "rpm" << YAML::Value << num(m.lidar.rpm);
  emitTransform(out, "T_imu_lidar", m.lidar.T_imu_lidar);
  out << YAML::Key << "time_offset_ns" << YAML::Value << m.lidar.time_offset_ns;
  out << YAML::EndMap;

  out << YAML::Key << "imu" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "port" << YAML::Value << m.imu.port;
  out << YAML::Key << "rate_hz" << YAML::Value << num(m.imu.rate_hz);
  out << YAML::Key << "gyro_noise_density" << YAML::Value << num(m.imu.gyro_noise_density);
  out << YAML::Key << "acc_noise_density" << YAML::Value << num(m.imu.acc_noise_density);
  out << YAML::Key << "gyro_bias_random_walk" << YAML::Value << num(m.imu.gyro_bias_random_walk);
  out << YAML::Key << "acc_bias_random_walk" << YAML::Value << num(m.imu.acc_bias_random_walk);
  out << YAML::Key << "time_offset_ns" << YAML::Value << m.imu.time_offset_ns;
  out << YAML::EndMap;

  out << YAML::Key << "wheel" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "iface" << YAML::Value << m.wheel.iface;
  out << YAML::Key << "dbc" << YAML::Value << m.wheel.dbc;
  out << YAML::Key << "message" << YAML::Value << m.wheel.message;
  out << YAML::Key << "signals" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "left" << YAML::Value << m.wheel.signal_left;
  out << YAML::Key << "right" << YAML::Value << m.wheel.signal_right;
  if (!m.wheel.signal_counter.empty()) out << YAML::Key << "counter" << YAML::Value << m.wheel.signal_counter;
  if (!m.wheel.signal_checksum.empty()) out << YAML::Key << "checksum" << YAML::Value << m.wheel.signal_checksum;
  out << YAML::EndMap;
  out << YAML::Key << "checksum_kind" << YAML::Value << m.wheel.checksum_kind;
  out << YAML::Key << "kind" << YAML::Value << m.wheel.kind;
  out << YAML::Key << "ticks_per_rev" << YAML::Value << m.wheel.ticks_per_rev;
  out << YAML::Key << "rate_hz" << YAML::Value << num(m.wheel.rate_hz);
  out << YAML::Key << "diameter_left_m" << YAML::Value << num(m.wheel.diameter_left_m);
  out << YAML::Key << "diameter_right_m" << YAML::Value << num(m.wheel.diameter_right_m);
  out << YAML::Key << "track_width_m" << YAML::Value << num(m.wheel.track_width_m);
  emitTransform(out, "T_imu_wheel", m.wheel.T_imu_wheel);
  out << YAML::Key << "time_offset_ns" << YAML::Value << m.wheel.time_offset_ns;
  out << YAML::EndMap;
  out << YAML::EndMap;  // sensors
  if (m.T_imu_vehicle) {
    out << YAML::Key << "vehicle" << YAML::Value << YAML::BeginMap;
    emitTransform(out, "T_imu_vehicle", *m.T_imu_vehicle);
    out << YAML::EndMap;
  }

  out << YAML::Key << "gravity_mps2" << YAML::Value << YAML::Flow << YAML::BeginSeq << num(m.gravity_mps2.x())
      << num(m.gravity_mps2.y()) << num(m.gravity_mps2.z()) << YAML::EndSeq;
  if (!m.ground_truth.empty()) {
    out << YAML::Key << "ground_truth" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "file" << YAML::Value << m.ground_truth;
    out << YAML::Key << "frame" << YAML::Value << m.ground_truth_frame;
    out << YAML::EndMap;
  }
  out << YAML::EndMap;

  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error(fmt::format("{}: cannot write", path.string()));
  f << "# liwo recording manifest, format v1 (docs/recording.md)\n" << out.c_str() << "\n";
  if (!f) throw std::runtime_error(fmt::format("{}: write failed", path.string()));
}

}  // namespace liwo
