mode: [lio
&a b: *a
? [x, y]
: z
sensors: {lidar: !!binary aGVsbG8=, imu: ~}
extrinsics: {T_imu_lidar: {xyz: [.inf, 1e400, -0], quat_xyzw: [0,0,0,2]}}
