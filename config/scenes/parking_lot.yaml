# An open parking lot: two aisles joined by U-turns (an oval, about 220 m), rows of parked cars, light poles,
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
