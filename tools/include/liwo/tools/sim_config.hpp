#pragma once
// A simulation scenario: the scene geometry, the vehicle's trajectory, the sensors and scripted events, read
// from a scene YAML (docs/simulator.md) or one of the built-in scenes (the same YAML, compiled in).
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "liwo/tools/sim_imu.hpp"
#include "liwo/tools/sim_lidar.hpp"
#include "liwo/tools/sim_realism.hpp"
#include "liwo/tools/sim_scene.hpp"
#include "liwo/tools/sim_trajectory.hpp"
#include "liwo/tools/sim_wheel.hpp"

namespace liwo::sim {

struct SimConfig {
  std::string name;
  SceneGeometry geometry;
  TrajectorySpec trajectory;
  LidarSimConfig lidar;
  ImuSimConfig imu;
  double imu_gyro_bias_sigma = 0.0;  // initial biases drawn per seed with these sigmas (rad/s, m/s^2)
  double imu_acc_bias_sigma = 0.0;
  WheelSimConfig wheel;
  Eigen::Vector3d gravity_mps2 = Eigen::Vector3d(0.0, 0.0, -9.80665);
  RealismConfig realism;  // the hard world (off unless the scene has a `realism:` block or --hard)
};

struct SceneError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Names of the built-in scenes: urban_loop, parking_lot, corridor, hills, slip.
std::vector<std::string> builtinSceneNames();
// The YAML text of a built-in scene (throws SceneError for an unknown name).
const std::string& builtinSceneYaml(const std::string& name);
// Parses a scene YAML; `source` names it in errors (which also name the key). hard: the realism starts from
// hardRealism() (liwo-sim --hard), and the scene's `realism:` keys, if any, apply on top.
SimConfig parseScene(const std::string& yaml_text, const std::string& source, bool hard = false);
// A built-in name or a path to a YAML file.
SimConfig loadScene(const std::string& name_or_path, bool hard = false);

}  // namespace liwo::sim
