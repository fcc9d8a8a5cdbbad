# A long featureless tunnel: two parallel walls and a ceiling with nothing along the driving axis, so the LiDAR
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
