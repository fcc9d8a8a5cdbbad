#pragma once
// Lidar mode: is a sweep's solution kinematically plausible next to its constant-velocity prediction? Over one
// sweep (~0.1 s) a vehicle's motion departs from constant velocity by a·T²/2 (~2.5 cm at 5 m/s²), so an end pose
// half a metre or more from the prediction is a wrong registration (a weak or aliased geometry: a row of identical
// parked cars, a long wall), not motion. Such a sweep is solved again from the prediction with a tight motion
// prior, and it does not go into the map: one failed sweep is caught and recovered instead of being extrapolated
// by the next prediction (a 1 m jump predicts the next one) and written into the map.
#include <Eigen/Geometry>

namespace liwo {

struct SweepCheckConfig {
  double max_translation_m = 0.5;  // end pose vs prediction; 0 = no check
  double max_rotation_rad = 0.1;
  double retry_sigma_p_m = 0.05;  // the re-solve's constant-velocity prior, per sweep
  double retry_sigma_q_rad = 0.01;
};

struct SweepCheck {
  double translation_m = 0.0;  // |p_solved - p_predicted| of the end pose
  double rotation_rad = 0.0;   // angle of R_predicted^T R_solved
  bool plausible = true;
};

SweepCheck checkAgainstPrediction(const Eigen::Isometry3d& predicted_end, const Eigen::Isometry3d& solved_end,
                                  const SweepCheckConfig& cfg);

}  // namespace liwo
