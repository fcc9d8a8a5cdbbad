#include "liwo/tools/sim_config.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "liwo/drivers/velodyne_calibration.hpp"

namespace liwo::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A YAML node with its key path, so that each error names the key.
struct Node {
  YAML::Node node;
  std::string path;
  const std::string* source;

  [[noreturn]] void fail(const std::string& what) const {
    throw SceneError(fmt::format("{}: '{}': {}", *source, path.empty() ? "<top>" : path, what));
  }
  // Lookups go through a const node: yaml-cpp's non-const operator[] would create (invalid) zombie nodes.
  Node at(const std::string& key) const {
    const YAML::Node& n = node;
    return {n.IsMap() ? n[key] : YAML::Node(YAML::NodeType::Undefined), path.empty() ? key : path + "." + key,
            source};
  }
  Node at(size_t i) const {
    const YAML::Node& n = node;
    return {n[i], fmt::format("{}[{}]", path, i), source};
  }
  bool has(const std::string& key) const {
    const YAML::Node& n = node;
    return n.IsMap() && static_cast<bool>(n[key]);
  }
  size_t size() const {
    if (!node) fail("missing");
    if (!node.IsSequence()) fail("must be a list");
    return node.size();
  }
  double num() const {
    if (!node) fail("missing");
    try {
      const double v = node.as<double>();
      if (!std::isfinite(v)) fail("must be finite");
      return v;
    } catch (const YAML::Exception&) {
      fail("must be a number");
    }
  }
  double num(const std::string& key, double fallback) const { return has(key) ? at(key).num() : fallback; }
  double positive(const std::string& key, double fallback) const {
    const double v = num(key, fallback);
    if (!(v > 0)) at(key).fail(fmt::format("must be > 0, got {}", v));
    return v;
  }
  double nonNegative(const std::string& key, double fallback) const {
    const double v = num(key, fallback);
    if (!(v >= 0)) at(key).fail(fmt::format("must be >= 0, got {}", v));
    return v;
  }
  std::string str() const {
    if (!node || !node.IsScalar()) fail("must be a string");
    return node.as<std::string>();
  }
  std::string str(const std::string& key, const std::string& fallback) const {
    return has(key) ? at(key).str() : fallback;
  }
  bool flag(const std::string& key, bool fallback) const {
    if (!has(key)) return fallback;
    try {
      return at(key).node.as<bool>();
    } catch (const YAML::Exception&) {
      at(key).fail("must be true or false");
    }
  }
  Eigen::VectorXd vec(int n) const {
    if (!node) fail("missing");
    if (!node.IsSequence() || static_cast<int>(node.size()) != n)
      fail(fmt::format("must be a list of {} numbers", n));
    Eigen::VectorXd v(n);
    for (int i = 0; i < n; ++i) v[i] = at(static_cast<size_t>(i)).num();
    return v;
  }
  Eigen::Isometry3d transform() const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    if (has("translation")) T.translation() = at("translation").vec(3);
    if (has("rotation_xyzw")) {
      const Eigen::Vector4d q = at("rotation_xyzw").vec(4);
      if (std::abs(q.norm() - 1.0) > 1e-6) at("rotation_xyzw").fail("not a unit quaternion");
      T.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
    }
    return T;
  }
};

void addObject(const Node& o, SimConfig& c, const Eigen::Vector2d* at_override) {
  const std::string type = o.at("type").str();
  if (type == "row") {  // copies of `item` every spacing_m along the segment from -> to
    const Eigen::Vector2d from = o.at("from").vec(2), to = o.at("to").vec(2);
    const double spacing = o.positive("spacing_m", 10.0);
    const int n = static_cast<int>(std::floor((to - from).norm() / spacing + 1e-9)) + 1;
    if (n > 100000) o.at("spacing_m").fail("too many objects in a row");
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d p =
          n == 1 ? from : Eigen::Vector2d(from + (to - from) * (i * spacing / (to - from).norm()));
      addObject(o.at("item"), c, &p);
    }
    return;
  }
  const Eigen::Vector2d xy =
      at_override ? *at_override : Eigen::Vector2d(o.at("center").vec(type == "box" ? 3 : 2).head<2>());
  const double z0 = c.geometry.ground.height(xy.x(), xy.y());  // objects stand on the ground
  const double yaw = o.num("yaw_deg", 0.0) * kDeg;
  if (type == "building" || type == "car") {
    const Eigen::Vector3d size =
        type == "car" ? Eigen::Vector3d(4.5, 1.8, 1.5) : Eigen::Vector3d(o.at("size").vec(3));
    if ((size.array() <= 0).any()) o.at("size").fail("sizes must be > 0");
    const double refl = o.num("reflectivity", type == "car" ? 0.7 : 0.5);
    c.geometry.boxes.push_back({Eigen::Vector3d(xy.x(), xy.y(), z0 + 0.5 * size.z()), 0.5 * size, yaw, refl});
  } else if (type == "box") {
    const Eigen::Vector3d center =
        at_override ? Eigen::Vector3d(xy.x(), xy.y(), o.at("z_m").num()) : Eigen::Vector3d(o.at("center").vec(3));
    const Eigen::Vector3d size = o.at("size").vec(3);
    if ((size.array() <= 0).any()) o.at("size").fail("sizes must be > 0");
    c.geometry.boxes.push_back({center, 0.5 * size, yaw, o.num("reflectivity", 0.5)});
  } else if (type == "pole") {
    c.geometry.cylinders.push_back(
        {xy, z0, z0 + o.positive("height_m", 7.0), o.positive("radius_m", 0.12), o.num("reflectivity", 0.6)});
  } else if (type == "tree") {
    const double th = o.positive("trunk_height_m", 3.0), cr = o.positive("crown_radius_m", 2.0);
    c.geometry.cylinders.push_back({xy, z0, z0 + th, o.positive("trunk_radius_m", 0.2), 0.3});
    c.geometry.spheres.push_back({Eigen::Vector3d(xy.x(), xy.y(), z0 + th + 0.8 * cr), cr, 0.25, true});
  } else {
    o.at("type").fail(fmt::format("unknown object type '{}' (building, car, box, pole, tree, row)", type));
  }
}

Range range(const Node& n, const std::string& key, const Range& fallback) {
  if (!n.has(key)) return fallback;
  const Node v = n.at(key);
  Range r;
  if (v.node.IsSequence()) {
    const Eigen::VectorXd x = v.vec(2);
    r = {x[0], x[1]};
  } else {
    r.lo = r.hi = v.num();
  }
  if (!(r.lo >= 0.0 && r.hi >= r.lo)) v.fail("must be a number >= 0 or a range [lo, hi] with 0 <= lo <= hi");
  return r;
}

void parseRealism(const Node& n, RealismConfig& r) {
  static const char* const kKeys[] = {"preset",
                                      "ground_roughness_m",
                                      "ground_waves",
                                      "ground_wavelength_m",
                                      "ride_cutoff_wavelength_m",
                                      "curb_height_m",
                                      "curb_offset_m",
                                      "facade_relief_m",
                                      "foliage_scatter",
                                      "foliage_free_path_m",
                                      "bushes_per_100m",
                                      "cars_alongside",
                                      "cars_oncoming",
                                      "pedestrians",
                                      "lane_offset_m",
                                      "alongside_hold_s",
                                      "range_noise_m",
                                      "dropout_prob",
                                      "outlier_prob",
                                      "lidar_rotation_error_deg",
                                      "lidar_translation_error_m",
                                      "imu_mount_rotation_error_deg",
                                      "imu_mount_translation_error_m",
                                      "track_width_error",
                                      "wheel_radius_error",
                                      "imu_clock_offset_ms",
                                      "acc_vibration_rms_mps2",
                                      "gyro_vibration_rms_radps",
                                      "vibration_band_hz",
                                      "vibration_ref_speed_mps"};
  if (!n.node.IsMap()) n.fail("must be a map (e.g. {preset: hard})");
  for (const auto& kv : n.node) {
    const std::string key = kv.first.as<std::string>();
    if (std::find_if(std::begin(kKeys), std::end(kKeys), [&](const char* k) { return key == k; }) ==
        std::end(kKeys))
      n.at(key).fail("unknown realism key (docs/simulator.md, \"The hard world\")");
  }
  if (n.has("preset")) {
    if (n.at("preset").str() != "hard") n.at("preset").fail("the only preset is 'hard'");
    r = hardRealism();
  }
  r.enabled = true;
  r.ground_roughness_m = n.nonNegative("ground_roughness_m", r.ground_roughness_m);
  r.ground_waves = static_cast<int>(n.nonNegative("ground_waves", r.ground_waves));
  r.ground_wavelength_m = range(n, "ground_wavelength_m", r.ground_wavelength_m);
  if (r.ground_wavelength_m.lo <= 0.0) n.at("ground_wavelength_m").fail("wavelengths must be > 0");
  r.ride_cutoff_wavelength_m = n.positive("ride_cutoff_wavelength_m", r.ride_cutoff_wavelength_m);
  r.curb_height_m = n.nonNegative("curb_height_m", r.curb_height_m);
  r.curb_offset_m = n.positive("curb_offset_m", r.curb_offset_m);
  r.facade_relief_m = n.nonNegative("facade_relief_m", r.facade_relief_m);
  r.foliage_scatter = n.flag("foliage_scatter", r.foliage_scatter);
  r.foliage_free_path_m = n.positive("foliage_free_path_m", r.foliage_free_path_m);
  r.bushes_per_100m = n.nonNegative("bushes_per_100m", r.bushes_per_100m);
  r.cars_alongside = static_cast<int>(n.nonNegative("cars_alongside", r.cars_alongside));
  r.cars_oncoming = static_cast<int>(n.nonNegative("cars_oncoming", r.cars_oncoming));
  r.pedestrians = static_cast<int>(n.nonNegative("pedestrians", r.pedestrians));
  r.lane_offset_m = n.positive("lane_offset_m", r.lane_offset_m);
  if (r.lane_offset_m < 2.6) n.at("lane_offset_m").fail("must be >= 2.6 (two cars side by side)");
  r.alongside_hold_s = range(n, "alongside_hold_s", r.alongside_hold_s);
  r.range_noise_m = n.num("range_noise_m", r.range_noise_m);
  r.dropout_prob = n.num("dropout_prob", r.dropout_prob);
  r.outlier_prob = n.nonNegative("outlier_prob", r.outlier_prob);
  if (r.dropout_prob > 1.0 || r.outlier_prob > 1.0) n.fail("probabilities must be <= 1");
  r.lidar_rotation_error_deg = range(n, "lidar_rotation_error_deg", r.lidar_rotation_error_deg);
  r.lidar_translation_error_m = range(n, "lidar_translation_error_m", r.lidar_translation_error_m);
  r.imu_mount_rotation_error_deg = range(n, "imu_mount_rotation_error_deg", r.imu_mount_rotation_error_deg);
  r.imu_mount_translation_error_m = range(n, "imu_mount_translation_error_m", r.imu_mount_translation_error_m);
  r.track_width_error = n.nonNegative("track_width_error", r.track_width_error);
  r.wheel_radius_error = range(n, "wheel_radius_error", r.wheel_radius_error);
  r.imu_clock_offset_ms = range(n, "imu_clock_offset_ms", r.imu_clock_offset_ms);
  r.acc_vibration_rms_mps2 = n.nonNegative("acc_vibration_rms_mps2", r.acc_vibration_rms_mps2);
  r.gyro_vibration_rms_radps = n.nonNegative("gyro_vibration_rms_radps", r.gyro_vibration_rms_radps);
  r.vibration_band_hz = range(n, "vibration_band_hz", r.vibration_band_hz);
  r.vibration_ref_speed_mps = n.positive("vibration_ref_speed_mps", r.vibration_ref_speed_mps);
}

}  // namespace

SimConfig parseScene(const std::string& yaml_text, const std::string& source, bool hard) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw SceneError(fmt::format("{}: not valid YAML: {}", source, e.what()));
  }
  const Node top{root, "", &source};
  if (!root.IsMap()) top.fail("the scene must be a map");
  SimConfig c;
  c.name = top.at("name").str();

  if (top.has("ground")) {
    const Node g = top.at("ground");
    c.geometry.ground.z0_m = g.num("z0_m", 0.0);
    if (g.has("slope")) c.geometry.ground.slope = g.at("slope").vec(2);
    c.geometry.ground.reflectivity = g.num("reflectivity", 0.2);
    if (g.has("hills")) {
      const Node hs = g.at("hills");
      for (size_t i = 0; i < hs.size(); ++i) {
        const Node h = hs.at(i);
        c.geometry.ground.hills.push_back(
            {h.at("center").vec(2), h.at("height_m").num(), h.positive("sigma_m", 1.0)});
      }
    }
  }
  if (top.has("objects")) {
    const Node os = top.at("objects");
    for (size_t i = 0; i < os.size(); ++i) addObject(os.at(i), c, nullptr);
  }

  const Node t = top.at("trajectory");
  TrajectorySpec& ts = c.trajectory;
  if (t.has("start")) ts.start_xy = t.at("start").vec(2);
  ts.start_yaw_rad = t.num("start_yaw_deg", 0.0) * kDeg;
  ts.imu_height_m = t.num("imu_height_m", 0.5);
  ts.loop = t.flag("loop", false);
  ts.max_acc_mps2 = t.positive("max_acc_mps2", 1.0);
  ts.turn_ramp_fraction = t.positive("turn_ramp_fraction", 0.25);
  if (ts.turn_ramp_fraction > 0.5) t.at("turn_ramp_fraction").fail("must be <= 0.5");
  const Node path = t.at("path");
  for (size_t i = 0; i < path.size(); ++i) {
    const Node s = path.at(i);
    if (s.has("straight_m")) {
      ts.path.push_back({s.positive("straight_m", 1.0), 0.0});
    } else if (s.has("turn_deg")) {
      ts.path.push_back({s.positive("length_m", 10.0), s.at("turn_deg").num() * kDeg});
    } else {
      s.fail("a path segment needs straight_m or turn_deg (+ length_m)");
    }
  }
  const Node speed = t.at("speed");
  for (size_t i = 0; i < speed.size(); ++i)
    ts.phases.push_back({speed.at(i).nonNegative("speed_mps", 0.0), speed.at(i).nonNegative("hold_s", 0.0)});
  if (ts.phases.empty() || ts.phases.front().speed_mps != 0.0 || ts.phases.front().hold_s < 1.0)
    t.at("speed").fail("must start with a standstill (speed_mps: 0, hold_s >= 1) for static initialisation");
  ts.repeat_from = static_cast<int>(t.num("repeat_from", -1));
  if (ts.repeat_from >= static_cast<int>(ts.phases.size())) t.at("repeat_from").fail("beyond the speed list");

  const Node sensors = top.at("sensors");
  if (sensors.has("lidar")) {
    const Node l = sensors.at("lidar");
    const auto model = velodyne::modelFromName(l.str("model", "VLP16"));
    if (!model) l.at("model").fail("unknown model (VLP16, VLP32C, HDL32E)");
    c.lidar.model = *model;
    const std::string mode = l.str("return_mode", "strongest");
    if (mode == "strongest")
      c.lidar.mode = velodyne::ReturnMode::Strongest;
    else if (mode == "last")
      c.lidar.mode = velodyne::ReturnMode::Last;
    else if (mode == "dual")
      c.lidar.mode = velodyne::ReturnMode::Dual;
    else
      l.at("return_mode").fail("must be strongest, last or dual");
    c.lidar.rpm = l.positive("rpm", 600.0);
    if (c.lidar.rpm < 300 || c.lidar.rpm > 1200) l.at("rpm").fail("must be 300..1200");
    c.lidar.max_range_m = l.positive("max_range_m", 100.0);
    c.lidar.min_range_m = l.nonNegative("min_range_m", 0.8);
    c.lidar.range_noise_m = l.nonNegative("range_noise_m", 0.02);
    c.lidar.dropout_prob = l.nonNegative("dropout_prob", 0.01);
    c.lidar.foliage_pass_prob = l.nonNegative("foliage_pass_prob", 0.4);
    if (l.has("T_imu_lidar")) c.lidar.T_imu_lidar = l.at("T_imu_lidar").transform();
  }
  if (sensors.has("imu")) {
    const Node i = sensors.at("imu");
    c.imu.rate_hz = i.positive("rate_hz", 200.0);
    c.imu.gyro_noise_density = i.nonNegative("gyro_noise_density", c.imu.gyro_noise_density);
    c.imu.acc_noise_density = i.nonNegative("acc_noise_density", c.imu.acc_noise_density);
    c.imu.gyro_bias_random_walk = i.nonNegative("gyro_bias_random_walk", c.imu.gyro_bias_random_walk);
    c.imu.acc_bias_random_walk = i.nonNegative("acc_bias_random_walk", c.imu.acc_bias_random_walk);
    c.imu_gyro_bias_sigma = i.nonNegative("gyro_bias_sigma", 0.0);
    c.imu_acc_bias_sigma = i.nonNegative("acc_bias_sigma", 0.0);
  }
  if (sensors.has("wheel")) {
    const Node w = sensors.at("wheel");
    c.wheel.rate_hz = w.positive("rate_hz", 50.0);
    c.wheel.ticks_per_rev = static_cast<int>(w.positive("ticks_per_rev", 96));
    c.wheel.diameter_m = w.positive("diameter_m", 0.65);
    c.wheel.radius_error_left = w.num("radius_error_left", 0.0);
    c.wheel.radius_error_right = w.num("radius_error_right", 0.0);
    c.wheel.track_width_m = w.positive("track_width_m", 1.6);
    if (w.has("T_imu_wheel")) {
      c.wheel.T_imu_wheel = w.at("T_imu_wheel").transform();
    } else {
      c.wheel.T_imu_wheel.translation() = Eigen::Vector3d(0, 0, -ts.imu_height_m);
    }
  } else {
    c.wheel.T_imu_wheel.translation() = Eigen::Vector3d(0, 0, -ts.imu_height_m);
  }
  if (top.has("slip")) {
    const Node ss = top.at("slip");
    for (size_t i = 0; i < ss.size(); ++i) {
      const Node s = ss.at(i);
      SlipEvent e;
      e.t_begin_s = s.at("t_begin_s").num();
      e.t_end_s = s.at("t_end_s").num();
      if (e.t_end_s <= e.t_begin_s) s.at("t_end_s").fail("must be after t_begin_s");
      const std::string wh = s.str("wheels", "both");
      if (wh != "left" && wh != "right" && wh != "both") s.at("wheels").fail("must be left, right or both");
      e.left = wh != "right";
      e.right = wh != "left";
      e.ratio = s.at("ratio").num();
      if (e.ratio < -1.0) s.at("ratio").fail("must be >= -1 (a locked wheel)");
      c.wheel.slips.push_back(e);
    }
  }
  if (hard) c.realism = hardRealism();
  if (top.has("realism")) parseRealism(top.at("realism"), c.realism);
  return c;
}

SimConfig loadScene(const std::string& name_or_path, bool hard) {
  for (const auto& n : builtinSceneNames())
    if (n == name_or_path) return parseScene(builtinSceneYaml(n), "scene " + n, hard);
  std::ifstream f(name_or_path);
  if (!f) {
    std::string names;
    for (const auto& n : builtinSceneNames()) names += (names.empty() ? "" : ", ") + n;
    throw SceneError(
        fmt::format("'{}' is neither a built-in scene ({}) nor a readable file", name_or_path, names));
  }
  std::stringstream ss;
  ss << f.rdbuf();
  return parseScene(ss.str(), name_or_path, hard);
}

}  // namespace liwo::sim
