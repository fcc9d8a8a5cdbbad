#include "liwo/core/map_insertion.hpp"

#include "liwo/core/so3.hpp"

namespace liwo {

bool viewpointChanged(const Eigen::Isometry3d& last_inserted, const Eigen::Isometry3d& current,
                      const MapInsertionConfig& cfg) {
  const Eigen::Isometry3d d = last_inserted.inverse() * current;
  return d.translation().norm() >= cfg.min_translation_m || so3::log(d.linear()).norm() >= cfg.min_rotation_rad;
}

}  // namespace liwo
