// liwo-sim: simulates a drive through a scene and writes a recording v1 folder (docs/recording.md).
//   liwo-sim --scene urban_loop --seed 1 --duration 60 --out /tmp/rec
//   [--rpm 599.82] [--kaist-out DIR [--kaist-first-azimuth DEG]]   (the same drive in the KAIST layout too)
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "liwo/tools/kaist_writer.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"

namespace fs = std::filesystem;

namespace {

// The wheel DBC: --dbc, else $LIWO_CONFIG_DIR/dbc, the installed etc/liwo/dbc next to bin/, /etc/liwo/dbc,
// and the source tree this binary was built from.
fs::path findDbc(const std::string& given, const char* argv0) {
  if (!given.empty()) return given;
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("LIWO_CONFIG_DIR")) dirs.emplace_back(fs::path(env) / "dbc");
  std::error_code ec;
  const fs::path exe = fs::canonical("/proc/self/exe", ec);
  if (!ec) dirs.push_back(exe.parent_path().parent_path() / "etc/liwo/dbc");
  (void)argv0;
  dirs.emplace_back("/etc/liwo/dbc");
  dirs.emplace_back("/usr/local/etc/liwo/dbc");
  // Not __FILE__: ccache (CCACHE_BASEDIR) makes it relative to the build folder.
  dirs.push_back(fs::path(LIWO_SOURCE_CONFIG_DIR) / "dbc");
  for (const auto& d : dirs)
    if (fs::exists(d / "liwo_wheel.dbc")) return d / "liwo_wheel.dbc";
  throw std::runtime_error("liwo_wheel.dbc not found (pass --dbc or set LIWO_CONFIG_DIR)");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "liwo-sim: simulated LiDAR (Velodyne packets), IMU datagrams and wheel CAN frames, with ground truth"};
  std::string scene, out, dbc, topview;
  uint64_t seed = 1;
  double duration = 60.0, topview_t = 10.0;
  bool no_noise = false, no_lidar = false, list = false, hard = false;
  std::string print_scene;
  app.add_option("--scene", scene, "built-in scene name or path to a scene YAML");
  app.add_option("--seed", seed, "random seed (same seed, same bytes)");
  app.add_option("--duration", duration, "simulated seconds")->check(CLI::PositiveNumber);
  app.add_option("--out", out, "output folder (created)");
  app.add_option("--dbc", dbc, "wheel DBC file (default: liwo_wheel.dbc from the config folder)");
  app.add_flag("--no-noise", no_noise, "exact IMU, no LiDAR noise or dropouts");
  app.add_flag("--no-lidar", no_lidar, "IMU and wheels only");
  app.add_flag("--hard", hard,
               "the hard world: the default realism block (rough ground, curbs, movers, calibration errors, "
               "IMU clock offset and vibration, ...; docs/simulator.md), under the scene's own realism keys");
  app.add_option("--topview", topview, "debug: write a top view PGM of one sweep");
  app.add_option("--topview-time", topview_t, "start time of that sweep (s)");
  double rpm = 0.0;
  app.add_option("--rpm", rpm, "LiDAR rotation rate instead of the scene's (a real '600 rpm' turns at 599-601)")
      ->check(CLI::Range(300.0, 1200.0));
  std::string kaist_out;
  double kaist_az = 0.0;
  app.add_option("--kaist-out", kaist_out,
                 "also write the drive in the KAIST Complex Urban layout (scans cut every 100 ms) to this folder");
  app.add_option("--kaist-first-azimuth", kaist_az, "azimuth (deg, clockwise) at which the first KAIST scan starts")
      ->check(CLI::Range(0.0, 360.0));
  app.add_flag("--list-scenes", list, "print the built-in scene names");
  app.add_option("--print-scene", print_scene, "print a built-in scene's YAML");
  CLI11_PARSE(app, argc, argv);
  try {
    if (list) {
      for (const auto& n : liwo::sim::builtinSceneNames()) std::cout << n << "\n";
      return 0;
    }
    if (!print_scene.empty()) {
      std::cout << liwo::sim::builtinSceneYaml(print_scene);
      return 0;
    }
    if (scene.empty() || out.empty()) {
      std::cerr << "liwo-sim: --scene and --out are required\n" << app.help();
      return 2;
    }
    liwo::sim::SimConfig cfg = liwo::sim::loadScene(scene, hard);
    if (rpm > 0.0) cfg.lidar.rpm = rpm;
    liwo::sim::SimOptions opt;
    opt.seed = seed;
    opt.duration_s = duration;
    opt.out_dir = out;
    opt.dbc_path = findDbc(dbc, argv[0]);
    opt.noise = !no_noise;
    opt.lidar = !no_lidar;
    opt.generator = fmt::format("liwo-sim scene={} seed={} duration={}{}{}", cfg.name, seed, duration,
                                no_noise ? " no-noise" : "", cfg.realism.enabled ? " hard" : "");
    std::vector<Eigen::Vector3f> points;
    if (!topview.empty()) {
      opt.topview_t_s = topview_t;
      opt.topview_points = &points;
    }
    const liwo::sim::SimStats s = liwo::sim::runSimulation(cfg, opt);
    if (!topview.empty()) {
      Eigen::Vector2d c = Eigen::Vector2d::Zero();
      for (const auto& p : points) c += p.head<2>().cast<double>();
      if (!points.empty()) c /= static_cast<double>(points.size());
      liwo::sim::writeTopViewPgm(topview, points, c, 60.0, 0.1, &cfg.geometry.ground);
    }
    fmt::print(
        "liwo-sim: {} {:.1f} s -> {}: {} lidar packets, {} position packets, {} imu, {} wheel frames, "
        "{} gt poses; max horizontal acc {:.2f} m/s^2; {} primitives, {} movers; {:.2f} s wall ({:.3f} s per "
        "simulated s)\n",
        cfg.name, duration, out, s.lidar_packets, s.position_packets, s.imu_datagrams, s.wheel_frames, s.gt_poses,
        s.max_horizontal_acc_mps2, s.primitives, s.movers, s.wall_s, s.wall_s / duration);
    if (!kaist_out.empty()) {
      liwo::kaist::LayoutWriterOptions ko;
      ko.first_azimuth_deg = kaist_az;
      const auto k = liwo::kaist::writeKaistLayout(out, kaist_out, ko);
      fmt::print("liwo-sim: KAIST layout -> {}: {} scans ({} points) covering {:.2f}..{:.2f} deg, starting at "
                 "{:.1f} deg first and {:.1f} deg last; {} imu, {} encoder samples, {} poses\n",
                 kaist_out, k.scans, k.points, k.min_scan_rotation_deg, k.max_scan_rotation_deg,
                 k.first_scan_start_deg, k.last_scan_start_deg, k.imu_samples, k.encoder_samples, k.poses);
    }
  } catch (const std::exception& e) {
    std::cerr << "liwo-sim: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
