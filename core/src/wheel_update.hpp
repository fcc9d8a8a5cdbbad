#pragma once
// liwo, after a sweep's solve: the slip test of the wheels against the solution (wheel_slip.hpp), then the online
// wheel calibration from the map-anchored travel (wheel_observation.hpp). Private to core/src.
#include <span>

#include "liwo/core/estimator_config.hpp"
#include "liwo/core/preintegration.hpp"
#include "liwo/core/types.hpp"
#include "liwo/core/wheel_calibration.hpp"
#include "liwo/core/wheel_slip.hpp"

namespace liwo {

struct WheelUpdateInputs {
  const NavState& prev_end;                // the previous sweep's end state
  const NavState& end;                     // this sweep's solved end state
  const Preintegration& preint;            // of [prev_end, end]
  std::span<const WheelSample> wheel;      // at the calibrated scale (what the residuals used)
  std::span<const WheelSample> raw_wheel;  // as received (what the calibration observes)
  const InertialTermsConfig& inertial;     // with the calibrated track
  bool lidar_ok = false;                   // enough residuals and not degenerate: the map anchors the travel
  Mode terms_mode = Mode::kLiwo;           // kLio while the wheel was already slipping
};

// Updates the slip state and the calibration; the calibration is not updated while slipping (the wheels lie) nor
// in a LiDAR-weak sweep (then nothing but the wheels observes the travel).
WheelSlipCheck updateWheelModel(const WheelUpdateInputs& in, const EstimatorConfig& cfg,
                                WheelSlipState& slip_state, WheelCalibration& calibration);

}  // namespace liwo
