# A city block loop (about 560 m): buildings on both sides, poles, trees, parked cars, a gentle grade.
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
