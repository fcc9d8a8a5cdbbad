#include "liwo/core/sweep_check.hpp"

#include "liwo/core/so3.hpp"

namespace liwo {

SweepCheck checkAgainstPrediction(const Eigen::Isometry3d& predicted_end, const Eigen::Isometry3d& solved_end,
                                  const SweepCheckConfig& cfg) {
  SweepCheck c;
  c.translation_m = (solved_end.translation() - predicted_end.translation()).norm();
  c.rotation_rad = so3::log(predicted_end.linear().transpose() * solved_end.linear()).norm();
  c.plausible = cfg.max_translation_m <= 0.0 ||
                (c.translation_m <= cfg.max_translation_m && c.rotation_rad <= cfg.max_rotation_rad);
  return c;
}

}  // namespace liwo
