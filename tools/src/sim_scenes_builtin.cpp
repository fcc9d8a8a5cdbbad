// Generated from config/scenes/*.yaml (tests/unit/tools_sim_scene_test.cpp checks they stay equal).
#include <map>

#include "liwo/tools/sim_config.hpp"

namespace liwo::sim {
namespace {

const std::map<std::string, std::string>& scenes() {
  static const std::map<std::string, std::string> m = {
      {"urban_loop",
       R"liwoyaml(# A city block loop (about 560 m): buildings on both sides, poles, trees, parked cars, a gentle grade.
# Closed path: the vehicle comes back to its start every lap (loop closure for the estimator's drift check).
name: urban_loop
ground: {z0_m: 0.0, slope: [0.01, 0.005], reflectivity: 0.2}
objects:
  - {type: row, from: [-10, -15], to: [140, -15], spacing_m: 20, item: {type: building, size: [15, 10, 12]}}
  - {type: row, from: [-10, 136], to: [140, 136], spacing_m: 20, item: {type: building, size: [15, 10, 16]}}
  - {type: row, from: [170.5, 10], to: [170.5, 110], spacing_m: 20, item: {type: building, size: [10, 15, 14]}}
  - {type: row, from: [-40.5, 10], to: [-40.5, 110], spacing_m: 20, item: {type: building, size: [10, 15, 9]}}
  - {type: row, from: [15, 17], to: [115, 17], spacing_m: 25, item: {type: building, size: [16, 10, 18]}}
  - {type: row, from: [15, 104], to: [115, 104], spacing_m: 25, item: {type: building, size: [16, 10, 11]}}
  - {type: building, center: [140, 60], size: [10, 40, 10], yaw_deg: 0}
  - {type: building, center: [-10, 60], size: [10, 40, 20], yaw_deg: 0}
  - {type: building, center: [65, 60], size: [30, 20, 25], yaw_deg: 30}
  - {type: row, from: [0, -6], to: [130, -6], spacing_m: 25, item: {type: pole, radius_m: 0.12, height_m: 7}}
  - {type: row, from: [0, 127], to: [130, 127], spacing_m: 25, item: {type: pole, radius_m: 0.12, height_m: 7}}
  - {type: row, from: [161.5, 25], to: [161.5, 95], spacing_m: 23, item: {type: pole, radius_m: 0.15, height_m: 8}}
  - {type: row, from: [-31.5, 25], to: [-31.5, 95], spacing_m: 23, item: {type: pole, radius_m: 0.15, height_m: 8}}
  - {type: row, from: [10, 8], to: [120, 8], spacing_m: 15, item: {type: tree, trunk_radius_m: 0.2, trunk_height_m: 2.5, crown_radius_m: 2.0}}
  - {type: row, from: [-17, 30], to: [-17, 90], spacing_m: 12, item: {type: tree, trunk_radius_m: 0.25, trunk_height_m: 3, crown_radius_m: 2.5}}
  - {type: row, from: [20, 112], to: [110, 112], spacing_m: 12, item: {type: car, yaw_deg: 0}}
  - {type: row, from: [150, 30], to: [150, 90], spacing_m: 15, item: {type: car, yaw_deg: 90}}
trajectory:
  start: [0, 0]
  start_yaw_deg: 0
  imu_height_m: 0.5
  loop: true
  path:
    - {straight_m: 130}
    - {turn_deg: 90, length_m: 40}
    - {straight_m: 70}
    - {turn_deg: 90, length_m: 40}
    - {straight_m: 130}
    - {turn_deg: 90, length_m: 40}
    - {straight_m: 70}
    - {turn_deg: 90, length_m: 40}
  max_acc_mps2: 1.5
  speed:
    - {speed_mps: 0, hold_s: 4}
    - {speed_mps: 8, hold_s: 12}
    - {speed_mps: 0, hold_s: 3}
    - {speed_mps: 7, hold_s: 15}
    - {speed_mps: 4, hold_s: 5}
    - {speed_mps: 8, hold_s: 20}
  repeat_from: 1
sensors:
  lidar: {model: VLP16, return_mode: strongest, rpm: 600, max_range_m: 100, range_noise_m: 0.02, dropout_prob: 0.01,
          T_imu_lidar: {translation: [0.2, 0.0, 1.3], rotation_xyzw: [0, 0, 0, 1]}}
  imu: {rate_hz: 200, gyro_noise_density: 1.7e-4, acc_noise_density: 2.0e-3, gyro_bias_random_walk: 2.0e-5,
        acc_bias_random_walk: 3.0e-4, gyro_bias_sigma: 0.002, acc_bias_sigma: 0.05}
  wheel: {rate_hz: 50, ticks_per_rev: 96, diameter_m: 0.65, radius_error_left: 0.003, radius_error_right: -0.002,
          track_width_m: 1.6}
)liwoyaml"},
      {"parking_lot",
       R"liwoyaml(# An open parking lot: two aisles joined by U-turns (an oval, about 220 m), rows of parked cars, light poles,
# trees at the edges and one low store building; slow driving with stops.
name: parking_lot
ground: {z0_m: 0.0, slope: [0.0, 0.0], reflectivity: 0.15}
objects:
  - {type: row, from: [0, -9], to: [60, -9], spacing_m: 2.7, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [0, 10.5], to: [60, 10.5], spacing_m: 2.7, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [1.3, 15], to: [60, 15], spacing_m: 5.4, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [0, 34.5], to: [60, 34.5], spacing_m: 2.7, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [5, 12.75], to: [65, 12.75], spacing_m: 20, item: {type: pole, radius_m: 0.15, height_m: 8}}
  - {type: row, from: [-30, -10], to: [-30, 36], spacing_m: 8, item: {type: tree, trunk_radius_m: 0.2, trunk_height_m: 2.5, crown_radius_m: 2.2}}
  - {type: row, from: [90, -10], to: [90, 36], spacing_m: 8, item: {type: tree, trunk_radius_m: 0.2, trunk_height_m: 2.5, crown_radius_m: 2.2}}
  - {type: building, center: [30, 62], size: [80, 20, 8]}
trajectory:
  start: [-10, 0]
  start_yaw_deg: 0
  imu_height_m: 0.5
  loop: true
  path:
    - {straight_m: 70}
    - {turn_deg: 180, length_m: 40}
    - {straight_m: 70}
    - {turn_deg: 180, length_m: 40}
  max_acc_mps2: 1.0
  speed:
    - {speed_mps: 0, hold_s: 4}
    - {speed_mps: 4, hold_s: 15}
    - {speed_mps: 0, hold_s: 3}
    - {speed_mps: 3, hold_s: 10}
    - {speed_mps: 4, hold_s: 20}
  repeat_from: 1
sensors:
  lidar: {model: VLP16, return_mode: dual, rpm: 600, max_range_m: 100, range_noise_m: 0.02, dropout_prob: 0.01,
          T_imu_lidar: {translation: [0.2, 0.0, 1.3], rotation_xyzw: [0, 0, 0, 1]}}
  imu: {rate_hz: 200, gyro_noise_density: 1.7e-4, acc_noise_density: 2.0e-3, gyro_bias_random_walk: 2.0e-5,
        acc_bias_random_walk: 3.0e-4, gyro_bias_sigma: 0.002, acc_bias_sigma: 0.05}
  wheel: {rate_hz: 50, ticks_per_rev: 96, diameter_m: 0.65, track_width_m: 1.6}
)liwoyaml"},
      {"corridor",
       R"liwoyaml(# A long featureless tunnel: two parallel walls and a ceiling with nothing along the driving axis, so the LiDAR
# cannot observe motion along x (a degenerate case the wheels and IMU must carry).
name: corridor
ground: {z0_m: 0.0, slope: [0.0, 0.0], reflectivity: 0.2}
objects:
  - {type: box, center: [3975, 4.25, 3.0], size: [8050, 0.5, 6.0], reflectivity: 0.5}
  - {type: box, center: [3975, -4.25, 3.0], size: [8050, 0.5, 6.0], reflectivity: 0.5}
  - {type: box, center: [3975, 0.0, 5.25], size: [8050, 9.0, 0.5], reflectivity: 0.4}
trajectory:
  start: [0, 0]
  start_yaw_deg: 0
  imu_height_m: 0.5
  loop: false
  path:
    - {straight_m: 7900}
  max_acc_mps2: 1.0
  speed:
    - {speed_mps: 0, hold_s: 4}
    - {speed_mps: 10, hold_s: 20}
    - {speed_mps: 6, hold_s: 10}
    - {speed_mps: 12, hold_s: 30}
  repeat_from: 1
sensors:
  lidar: {model: VLP16, return_mode: strongest, rpm: 600, max_range_m: 100, range_noise_m: 0.02, dropout_prob: 0.01,
          T_imu_lidar: {translation: [0.2, 0.0, 1.3], rotation_xyzw: [0, 0, 0, 1]}}
  imu: {rate_hz: 200, gyro_noise_density: 1.7e-4, acc_noise_density: 2.0e-3, gyro_bias_random_walk: 2.0e-5,
        acc_bias_random_walk: 3.0e-4, gyro_bias_sigma: 0.002, acc_bias_sigma: 0.05}
  wheel: {rate_hz: 50, ticks_per_rev: 96, diameter_m: 0.65, radius_error_left: 0.002, radius_error_right: 0.001,
          track_width_m: 1.6}
)liwoyaml"},
      {"hills",
       R"liwoyaml(# Open rolling terrain (Gaussian hills up to 8 m, grades up to ~15 %) with sparse trees and poles: a loop of
# about 1 km that climbs and descends, so pitch, roll and gravity projection all vary.
name: hills
ground:
  z0_m: 0.0
  slope: [0.0, 0.0]
  reflectivity: 0.2
  hills:
    - {center: [60, 15], height_m: 6, sigma_m: 30}
    - {center: [190, -25], height_m: 8, sigma_m: 40}
    - {center: [300, 90], height_m: 5, sigma_m: 30}
    - {center: [150, 130], height_m: -4, sigma_m: 35}
    - {center: [20, 200], height_m: 7, sigma_m: 45}
    - {center: [-40, 90], height_m: 4, sigma_m: 25}
objects:
  - {type: row, from: [0, -12], to: [250, -12], spacing_m: 18, item: {type: tree, trunk_radius_m: 0.25, trunk_height_m: 3, crown_radius_m: 2.5}}
  - {type: row, from: [0, 202], to: [250, 202], spacing_m: 22, item: {type: tree, trunk_radius_m: 0.25, trunk_height_m: 3, crown_radius_m: 3}}
  - {type: row, from: [328, 30], to: [328, 160], spacing_m: 20, item: {type: pole, radius_m: 0.15, height_m: 8}}
  - {type: row, from: [-78, 30], to: [-78, 160], spacing_m: 20, item: {type: pole, radius_m: 0.15, height_m: 8}}
  - {type: building, center: [120, 40], size: [20, 12, 7], yaw_deg: 15}
  - {type: building, center: [250, 140], size: [14, 14, 9], yaw_deg: -20}
  - {type: building, center: [-30, 160], size: [18, 10, 6], yaw_deg: 40}
trajectory:
  start: [0, 0]
  start_yaw_deg: 0
  imu_height_m: 0.5
  loop: true
  path:
    - {straight_m: 250}
    - {turn_deg: 90, length_m: 70}
    - {straight_m: 150}
    - {turn_deg: 90, length_m: 70}
    - {straight_m: 250}
    - {turn_deg: 90, length_m: 70}
    - {straight_m: 150}
    - {turn_deg: 90, length_m: 70}
  max_acc_mps2: 1.5
  speed:
    - {speed_mps: 0, hold_s: 4}
    - {speed_mps: 9, hold_s: 25}
    - {speed_mps: 6, hold_s: 8}
    - {speed_mps: 11, hold_s: 25}
  repeat_from: 1
sensors:
  lidar: {model: HDL32E, return_mode: strongest, rpm: 600, max_range_m: 100, range_noise_m: 0.02, dropout_prob: 0.01,
          T_imu_lidar: {translation: [0.2, 0.0, 1.3], rotation_xyzw: [0, 0, 0, 1]}}
  imu: {rate_hz: 200, gyro_noise_density: 1.7e-4, acc_noise_density: 2.0e-3, gyro_bias_random_walk: 2.0e-5,
        acc_bias_random_walk: 3.0e-4, gyro_bias_sigma: 0.002, acc_bias_sigma: 0.05}
  wheel: {rate_hz: 50, ticks_per_rev: 96, diameter_m: 0.65, radius_error_left: -0.002, radius_error_right: 0.002,
          track_width_m: 1.6}
)liwoyaml"},
      {"slip",
       R"liwoyaml(# The parking-lot oval with scripted wheel slip: both wheels spinning while accelerating, one wheel slipping in a
# turn, and a short lock-up while braking. The wheel odometry lies there; the estimator must notice.
name: slip
ground: {z0_m: 0.0, slope: [0.0, 0.0], reflectivity: 0.15}
objects:
  - {type: row, from: [0, -9], to: [60, -9], spacing_m: 2.7, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [0, 10.5], to: [60, 10.5], spacing_m: 5.4, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [0, 34.5], to: [60, 34.5], spacing_m: 2.7, item: {type: car, yaw_deg: 90}}
  - {type: row, from: [5, 12.75], to: [65, 12.75], spacing_m: 20, item: {type: pole, radius_m: 0.15, height_m: 8}}
  - {type: row, from: [-30, -10], to: [-30, 36], spacing_m: 8, item: {type: tree, trunk_radius_m: 0.2, trunk_height_m: 2.5, crown_radius_m: 2.2}}
  - {type: row, from: [90, -10], to: [90, 36], spacing_m: 8, item: {type: tree, trunk_radius_m: 0.2, trunk_height_m: 2.5, crown_radius_m: 2.2}}
  - {type: building, center: [30, 62], size: [80, 20, 8]}
trajectory:
  start: [-10, 0]
  start_yaw_deg: 0
  imu_height_m: 0.5
  loop: true
  path:
    - {straight_m: 70}
    - {turn_deg: 180, length_m: 40}
    - {straight_m: 70}
    - {turn_deg: 180, length_m: 40}
  max_acc_mps2: 1.0
  speed:
    - {speed_mps: 0, hold_s: 4}
    - {speed_mps: 5, hold_s: 12}
    - {speed_mps: 0, hold_s: 3}
    - {speed_mps: 4, hold_s: 25}
  repeat_from: 1
slip:
  - {t_begin_s: 5.0, t_end_s: 7.0, wheels: both, ratio: 0.3}
  - {t_begin_s: 22.0, t_end_s: 24.0, wheels: left, ratio: 0.15}
  - {t_begin_s: 17.0, t_end_s: 17.8, wheels: both, ratio: -1.0}
  - {t_begin_s: 40.0, t_end_s: 43.0, wheels: right, ratio: -0.2}
sensors:
  lidar: {model: VLP16, return_mode: strongest, rpm: 600, max_range_m: 100, range_noise_m: 0.02, dropout_prob: 0.01,
          T_imu_lidar: {translation: [0.2, 0.0, 1.3], rotation_xyzw: [0, 0, 0, 1]}}
  imu: {rate_hz: 200, gyro_noise_density: 1.7e-4, acc_noise_density: 2.0e-3, gyro_bias_random_walk: 2.0e-5,
        acc_bias_random_walk: 3.0e-4, gyro_bias_sigma: 0.002, acc_bias_sigma: 0.05}
  wheel: {rate_hz: 50, ticks_per_rev: 96, diameter_m: 0.65, track_width_m: 1.6}
)liwoyaml"},
  };
  return m;
}

}  // namespace

std::vector<std::string> builtinSceneNames() {
  return {"urban_loop", "parking_lot", "corridor", "hills", "slip"};
}

const std::string& builtinSceneYaml(const std::string& name) {
  const auto it = scenes().find(name);
  if (it == scenes().end()) throw SceneError("unknown built-in scene '" + name + "'");
  return it->second;
}

}  // namespace liwo::sim
