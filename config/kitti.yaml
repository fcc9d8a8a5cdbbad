# liwo-run on KITTI odometry (HDL-64E, 10 Hz, motion-compensated scans, no IMU/wheels): LiDAR-only.
# The scans are rigid at the forward-facing instant (checked in tests/integration/core_kitti_test.cpp), so no
# per-point times. On ../shared/data/kitti00 no key here moves the result (voxel/keypoint sizes, gates, Huber,
# iterations, motion prior, ranges all within 0.003 m ATE): the 0.37 m ATE is set by poses.txt's constant-velocity
# fill of frames 0-14; where the poses are measured (frames 14-19) ATE is 0.008 m.
# Every key is optional; values shown are the tuned ones (units in the names).
mode: lidar
extrinsics:
  T_imu_lidar: [0, 0, 0, 0, 0, 0, 1]   # x y z qx qy qz qw; KITTI has no IMU here, so the "IMU" is the LiDAR
preprocess:
  voxel_size_m: 0.5        # paper Sec. IV-A.1
  min_range_m: 3.0         # the ego car's roof and body
  max_range_m: 100.0
  point_stride: 1
  keypoint_voxel_m: 1.5
  max_keypoints: 1500
map:
  voxel_size_m: 1.0        # paper Sec. IV-D
  max_points_per_voxel: 20
  min_point_spacing_m: 0.1
  max_distance_m: 150.0
lidar:
  neighbours: 20
  min_neighbours: 6
  max_plane_distance_m: 0.5
  min_planarity: 0.05
  planarity_power: 2.0
  point_variance_m2: 0.001  # P_L of eq. (14)
  huber_m: 0.1
  min_residuals: 50
  reuse_plane_within_m: 0.02  # later outer rounds keep a keypoint's plane if it moved less than this
solver:
  max_outer_iterations: 6
  max_solver_iterations: 4
  converged_translation_m: 0.001
  converged_rotation_rad: 0.0002
  time_budget_s: 0          # 0 = unlimited (offline)
  degenerate_min_eigenvalue: 5.0
lidar_mode:
  consistency_sigma_p_m: 0.01
  consistency_sigma_q_rad: 0.002
  cv_sigma_p_m: 1.0
  cv_sigma_q_rad: 0.1
guard:
  max_sweep_duration_s: 1.0
  max_time_gap_s: 1.0
  min_points: 100
