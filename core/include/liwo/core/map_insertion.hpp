#pragma once
// When a sweep goes into the map: only after the sensor has moved (or turned) enough since the last sweep that
// went in. Sweeps taken from (nearly) the same viewpoint add no new geometry, but they do add structure that is
// tied to the sensor rather than to the world: every laser of a spinning LiDAR sweeps one cone, and its returns
// of many sweeps from one spot (spurious ranges along the rays, beams stopping at random depths in foliage,
// a grazing ring on rough ground) pile up into thin patches lying on that cone. Those patches pass the plane
// checks (a cone is locally a plane, and it is thin because a beam's elevation is exact), and when the vehicle
// pulls away they hold each new sweep's cones onto the old ones: a pull towards zero motion, strong enough in the
// hard simulated world (parking_lot) to lose the track. Movers around a stopped vehicle (pedestrians) likewise
// leave no trail in the map. min_translation_m = 0 and min_rotation_rad = 0 insert every sweep.
#include <Eigen/Geometry>

namespace liwo {

struct MapInsertionConfig {
  double min_translation_m = 0.5;  // of the sweep-end IMU pose since the last sweep added to the map
  double min_rotation_rad = 0.1;   // or a turn of at least this much (about any axis)
  // The first sweep goes into the map down-sampled on this grid instead of preprocess.voxel_size_m (0 or not
  // finer: the same grid), so the map the standstill waits with is as dense as its repeated sweeps made it.
  double first_sweep_voxel_m = 0.2;
};

// True if a sweep ending at `current` should be added to a map whose last added sweep ended at `last_inserted`.
bool viewpointChanged(const Eigen::Isometry3d& last_inserted, const Eigen::Isometry3d& current,
                      const MapInsertionConfig& cfg);

}  // namespace liwo
