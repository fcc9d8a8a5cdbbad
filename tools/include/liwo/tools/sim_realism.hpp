#pragma once
// The "hard world": opt-in realism on top of a scene (a `realism:` block in the scene YAML, or liwo-sim --hard
// for the documented default block): rough ground and curbs, facade relief, scattering foliage and bushes,
// moving cars and pedestrians, LiDAR outliers, slightly wrong calibration in the manifest, an IMU clock offset
// and vibration. Everything is drawn per seed from the scene's seed (docs/simulator.md, "The hard world").
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <vector>

#include "liwo/tools/sim_scene.hpp"
#include "liwo/tools/sim_trajectory.hpp"

namespace liwo::sim {

struct SimConfig;

// A value drawn uniformly from [lo, hi] per seed (lo == hi: fixed).
struct Range {
  double lo = 0.0, hi = 0.0;
};

struct RealismConfig {
  bool enabled = false;  // false: the scene exactly as written (today's recordings, byte for byte)
  // 1. Ground roughness: `ground_waves` plane waves, wavelengths log-uniform in `ground_wavelength_m`,
  // amplitude proportional to the wavelength, |sum| <= ground_roughness_m. The vehicle rides on them through a
  // suspension: a wave of wavelength L moves the body by 1 / (1 + (ride_cutoff_wavelength_m / L)^4).
  double ground_roughness_m = 0.0;
  int ground_waves = 6;
  Range ground_wavelength_m{0.5, 5.0};
  double ride_cutoff_wavelength_m = 3.0;
  // Curbs: curb_height_m boxes along both road edges, curb_offset_m from the path (0: none).
  double curb_height_m = 0.0;
  double curb_offset_m = 5.0;
  // 2. Facade relief: pillars and floor ledges protruding up to facade_relief_m from building walls (0: flat).
  double facade_relief_m = 0.0;
  // 3. Foliage scatters: a crown returns from a depth drawn per firing (exponential, foliage_free_path_m);
  // past the crown the beam goes on. Bushes and hedges beside the road, bushes_per_100m of path.
  bool foliage_scatter = false;
  double foliage_free_path_m = 0.7;
  double bushes_per_100m = 0.0;
  // 4. Movers: cars driving beside the ego vehicle (same direction, matched speed for some seconds, one lane to
  // the right), oncoming cars (one lane to the left) and pedestrians on the sidewalks.
  int cars_alongside = 0;
  int cars_oncoming = 0;
  int pedestrians = 0;
  double lane_offset_m = 3.5;
  Range alongside_hold_s{8.0, 15.0};
  // 5. LiDAR: overrides of the scene's noise and dropouts (< 0: keep), random outlier returns.
  double range_noise_m = -1.0;
  double dropout_prob = -1.0;
  double outlier_prob = 0.0;
  // 6. Calibration written to the manifest, off the truth by: a rotation (random axis) and translation
  // (random direction) of T_imu_lidar and of T_imu_wheel (the IMU mounting), the track width (random sign) and
  // per-wheel radius errors (random signs; replace the scene's radius_error_*).
  Range lidar_rotation_error_deg{0.0, 0.0};
  Range lidar_translation_error_m{0.0, 0.0};
  Range imu_mount_rotation_error_deg{0.0, 0.0};
  Range imu_mount_translation_error_m{0.0, 0.0};
  double track_width_error = 0.0;  // fraction
  Range wheel_radius_error{0.0, 0.0};
  // 7. IMU clock: IMU stamps = true time + offset (random sign).
  Range imu_clock_offset_ms{0.0, 0.0};
  // 8. Vibration while moving (ImuSimConfig::acc_vibration_rms_mps2 and the others).
  double acc_vibration_rms_mps2 = 0.0;
  double gyro_vibration_rms_radps = 0.0;
  Range vibration_band_hz{10.0, 30.0};
  double vibration_ref_speed_mps = 8.0;
};

// The documented default block of liwo-sim --hard (docs/simulator.md).
RealismConfig hardRealism();

// What the seed drew: the calibration the manifest tells, the clock offset and the moving objects.
struct RealismDraw {
  Eigen::Isometry3d T_imu_lidar_written = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_imu_wheel_written = Eigen::Isometry3d::Identity();
  double track_width_written_m = 0.0;
  double lidar_rotation_error_deg = 0.0, lidar_translation_error_m = 0.0;
  double imu_mount_rotation_error_deg = 0.0, imu_mount_translation_error_m = 0.0;
  int64_t imu_clock_offset_ns = 0;
  std::vector<Mover> movers;
};

// Step 1 (before the trajectory): draws the ground waves, LiDAR noise, wheel radii, the written calibration,
// the clock offset and the vibration into cfg. Without realism, the written calibration is the truth.
RealismDraw drawRealism(SimConfig& cfg, uint64_t seed);
// The surface the vehicle body follows: the ground with its waves attenuated by the suspension.
Ground rideGround(const Ground& g, const RealismConfig& r);
// Step 2 (along the trajectory): curbs, facade relief and bushes into cfg.geometry, and the movers into draw.
void placeRealismObjects(SimConfig& cfg, const Trajectory& traj, uint64_t seed, RealismDraw& draw);

// Horizontal clearance of a point from the static primitives (box footprints, cylinders, spheres), in m.
double clearance(const SceneGeometry& g, const Eigen::Vector2d& xy);

}  // namespace liwo::sim
