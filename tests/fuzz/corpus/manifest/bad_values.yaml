format: liwo-recording          # required, exactly this
version: 2                      # required; readers refuse other versions
generator: "liwo-sim scene=urban_loop seed=1 duration=60"   # optional, informational
files:
  lidar_imu: lidar_imu.pcap
  wheels: wheels.log
sensors:
  lidar:
    model: VLP16                # VLP16 | VLP32C | HDL32E
    return_mode: strongest      # strongest | last | dual
    port: 2368                  # UDP destination port of data packets
    position_port: 8308         # UDP destination port of position packets
    rpm: 600                    # 300..1200
    T_imu_lidar:                # maps LiDAR-frame points into the IMU frame
      translation: [0.2, 0, 1.3]        # m
      rotation_xyzw: [0, 0, 0, 1]       # unit quaternion
    time_offset_ns: 0           # optional (default 0)
  imu:
    port: 7000
    rate_hz: -5
    gyro_noise_density: 0.00017     # rad/s/sqrt(Hz)     (white noise, continuous time)
    acc_noise_density: 0.002        # m/s^2/sqrt(Hz)
    gyro_bias_random_walk: 2e-05    # rad/s^2/sqrt(Hz)
    acc_bias_random_walk: 0.0003    # m/s^3/sqrt(Hz)
    time_offset_ns: 0
  wheel:
    iface: vcan0                # interface name in wheels.log
    dbc: liwo_wheel.dbc         # DBC file (relative to the folder)
    message: WHEEL_PULSES       # DBC message name
    signals:
      left: PULSE_RL            # rear left
      right: PULSE_RR           # rear right
      counter: COUNTER          # optional message counter
      checksum: CHECKSUM        # optional checksum signal
    checksum_kind: liwo_sum8    # none | liwo_sum8 (optional, default none)
    kind: pulse                 # pulse (rolling counters of ticks) | speed (wheel speed signals)
    ticks_per_rev: 96           # required (> 0) for kind pulse
    rate_hz: 50                 # nominal frame rate
    diameter_left_m: 0.65       # nominal diameters (the true ones may differ: that is for the estimator to find)
    diameter_right_m: 0.65
    track_width_m: 1.6          # distance between the rear wheels' contact points
    T_imu_wheel:                # wheel frame = rear-axle centre on the ground, x forward, in the IMU frame
      translation: [0, 0, -0.5]
      rotation_xyzw: [0, 0, 0, 1]
    time_offset_ns: 0
gravity_mps2: [0, 0, -9.80665]  # gravity in the world (ground-truth) frame; norm must be 9.7..9.9
ground_truth:                   # optional
  file: ground_truth.tum
  frame: imu                    # the poses are of the IMU frame (the only value in v1)
