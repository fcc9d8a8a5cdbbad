# Open rolling terrain (Gaussian hills up to 8 m, grades up to ~15 %) with sparse trees and poles: a loop of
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
