#pragma once
// What one liwo sweep tells the online wheel calibration (wheel_calibration.hpp): the travel of the wheel-frame
// origin from the previous sweep's end state to this one's, the gyro turn over the same interval, and the raw
// wheel integrals. End to end, not the sweep's own begin to end: the begin state may move away from the previous
// end (the consistency prior is soft), and that step is where the LiDAR's registration against the map corrects a
// travel the wheels got wrong; summed over a window the end-to-end travel telescopes to the map-anchored
// displacement, whatever each sweep's wheel terms pulled toward.
#include <cstdint>
#include <span>

#include "liwo/core/preintegration.hpp"
#include "liwo/core/types.hpp"
#include "liwo/core/wheel_calibration.hpp"

namespace liwo {

// prev_end and end: states of the IMU frame at preint's window ends. The travel is the chord lengthened to the arc
// of the turn, in the previous end's wheel frame (negative when reversing). gyro_yaw_rad: the gyro turn about the
// wheel z axis over the window at end.bg, as the slip test's SweepYaw has it. valid = false when the raw wheels do
// not cover the window or the preintegration is not valid.
WheelCalibrationObservation wheelCalibrationObservation(const NavState& prev_end, const NavState& end,
                                                        const Preintegration& preint, double gyro_yaw_rad,
                                                        std::span<const WheelSample> raw_wheel,
                                                        double track_width_m, int64_t max_gap_ns);

}  // namespace liwo
