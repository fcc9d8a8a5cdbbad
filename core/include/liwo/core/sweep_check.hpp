#pragma once
// Lidar mode: is a sweep's solution kinematically plausible next to its constant-velocity prediction? Over one
// sweep (~0.1 s) a vehicle's motion departs from constant velocity by a·T²/2 (~2.5 cm at 5 m/s²), so an end pose
// 0.2 m or more from the prediction is a wrong registration (a weak or aliased geometry: a row of identical
// parked cars, a long wall, open terrain), not motion. The limit was 0.5 m: in open terrain (hills) a sweep's
// registration scatters by 0.06-0.35 m at rest, and below 0.5 m that scatter became the next prediction's speed
// and grew (0.18, 0.32, 0.56 m per sweep) until the track was lost. Such a sweep is solved again from the
// prediction with a tight motion prior, and it does not go into the map: one failed sweep is caught and recovered
// instead of being extrapolated by the next prediction (a 1 m jump predicts the next one) and written into the
// map.
//
// The sweep after the first (and the first after a time jump) has no constant-velocity prediction: it is predicted
// at zero motion, and if its registration is degraded (translation information below
// solver.degenerate_min_eigenvalue) it is checked against that too (check_start). A car at rest during the first
// sweep moves a few centimetres in the next, so a metre there is a failed registration: in open terrain (hills,
// where the horizontal constraint comes from a few tree crowns whose planes, fitted to one sweep's sparse rings,
// are biased) the second sweep at rest lands 0.8 m away at a lower cost than the true pose, and the next
// predictions would extrapolate that speed. A well-constrained start sweep (a street) is believed: there a metre
// is a start while driving. A degraded start while driving fails the check once: the next sweep confirms the
// motion instead (the estimator keeps the retried sweep's own solution; if the next sweep, solved from where that
// motion leads, lands within the same limits of it, the motion was real and tracking resumes from it).
#include <Eigen/Geometry>

namespace liwo {

struct SweepCheckConfig {
  double max_translation_m = 0.2;  // end pose vs prediction; 0 = no check
  double max_rotation_rad = 0.1;
  double retry_sigma_p_m = 0.05;  // the re-solve's constant-velocity prior, per sweep
  double retry_sigma_q_rad = 0.01;
  bool check_start = true;  // check the sweep without a constant-velocity prediction against zero motion
};

struct SweepCheck {
  double translation_m = 0.0;  // |p_solved - p_predicted| of the end pose
  double rotation_rad = 0.0;   // angle of R_predicted^T R_solved
  bool plausible = true;
};

SweepCheck checkAgainstPrediction(const Eigen::Isometry3d& predicted_end, const Eigen::Isometry3d& solved_end,
                                  const SweepCheckConfig& cfg);

}  // namespace liwo
