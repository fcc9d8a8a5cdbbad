# liwod second vehicle profile (Toyota RAV4 with rear wheel speeds on CAN), mode liwo; run as liwod@rav4.
# Installed as /etc/liwo/liwod-rav4.yaml. The DBC path is relative to this file's folder.
mode: liwo
deadline_ms: 100

sensors:
  lidar:
    model: VLP-32C
    bind_address: 0.0.0.0
    port: 2369
    allowed_source: 192.168.2.201
    return_mode: strongest
    cut_azimuth_deg: 180.0
    slices: 2
    time_offset_ns: 0
  imu:
    port: 10111
    bind_address: 0.0.0.0
    allowed_source: 192.168.2.202
    time_offset_ns: 0
  can:
    iface: can0
    dbc: dbc/_toyota_2017.dbc
    time_offset_ns: 0             # added to the CAN frames' receive times
    wheel:
      kind: speed                 # speed (signals in km/h or m/s) | pulse (tick counters)
      left: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_RL}
      right: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_RR}
      diameter_left_m: 0.72
      diameter_right_m: 0.72
      track_width_m: 1.62

extrinsics:
  T_imu_lidar:
    xyz: [0.30, 0.0, 1.20]
    rpy_deg: [0.0, 0.0, 0.0]
  T_imu_wheel:                    # rear-axle midpoint in the IMU frame
    xyz: [-1.35, 0.0, -0.35]
    quat_xyzw: [0.0, 0.0, 0.0, 1.0]

noise:
  wheel_speed_noise_mps: 0.05

sync:
  max_wait_ms: 30                # a sweep waits at most this long for IMU/wheel data covering its end

# estimator:                     # optional: liwo-run's estimator keys (config/kitti.yaml) except mode/extrinsics
#   preprocess: {voxel_size_m: 0.5, max_keypoints: 1500}
#   solver: {time_budget_s: 0.085}  # default: deadline_ms minus 15 ms

dds:
  domain: 1
  odometry_topic: rt/rav4/liwo/odometry
  pose_topic: rt/rav4/liwo/pose
  status_topic: rt/rav4/liwo/status

threads:
  lock_memory: true
  lidar_rx: {priority: 80, cpus: [1]}
  imu_rx: {priority: 85, cpus: [1]}
  can_rx: {priority: 85, cpus: [1]}
  estimator: {priority: 70, cpus: [1]}
  publisher: {priority: 75, cpus: [1]}  # DDS writes: above the estimator, so odometry goes out at once

logging:
  level: info
  # latency_csv: /var/lib/liwo/latency.csv   # per-sweep stamps; /var/lib/liwo is the unit's StateDirectory
