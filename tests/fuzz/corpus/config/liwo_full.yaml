mode: liwo
deadline_ms: 50
sensors:
  lidar: {model: VLP-32C, bind_address: 10.0.0.1, port: 2369, allowed_source: 10.0.0.201, return_mode: dual, cut_azimuth_deg: 90.5, slices: 4}
  imu: {port: 10110, allowed_source: 10.0.0.202}
  can:
    iface: vcan0
    dbc: missing.dbc
    wheel:
      kind: pulse
      left: {message: WHL_PUL11, signal: WHL_PUL_RL}
      right: {message: WHL_PUL11, signal: WHL_PUL_RR}
      ticks_per_rev: 48
      diameter_left_m: 0.7
      diameter_right_m: 0.71
      track_width_m: 1.6
extrinsics:
  T_imu_lidar: {xyz: [1, 2, 3], rpy_deg: [0, 0, 90]}
  T_imu_wheel: {xyz: [-1, 0, 0], quat_xyzw: [0, 0, 0, 1]}
noise: {wheel_speed_noise_mps: 0.1}
dds: {domain: 7, odometry_topic: rt/car/odom}
threads: {lock_memory: true, estimator: {priority: 70, cpus: [0, 1]}}
logging: {level: debug}
