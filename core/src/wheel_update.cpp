#include "wheel_update.hpp"

#include "liwo/core/so3.hpp"
#include "liwo/core/wheel_observation.hpp"

namespace liwo {

WheelSlipCheck updateWheelModel(const WheelUpdateInputs& in, const EstimatorConfig& cfg,
                                WheelSlipState& slip_state, WheelCalibration& calibration) {
  SweepYaw yaw;  // the gyro's turn about the wheel z axis over the sweep, at the solved bias
  yaw.t_begin_ns = in.preint.tBeginNs();
  yaw.t_end_ns = in.preint.tEndNs();
  yaw.gyro_yaw_rad =
      in.preint.T_imu_wheel().linear().col(2).dot(so3::logQ(in.preint.delta().correctedGamma(in.end.bg)));
  yaw.valid = in.preint.stats().valid;
  const WheelSlipCheck slip = checkWheelSlip(slip_state, in.end, in.wheel, in.preint.gyroAtEnd(),
                                             in.preint.T_imu_wheel(), in.inertial, cfg.wheel_slip, yaw);
  WheelCalibrationObservation obs;
  if (in.lidar_ok && !slip.slipping && in.terms_mode == Mode::kLiwo) {
    obs = wheelCalibrationObservation(in.prev_end, in.end, in.preint, yaw.gyro_yaw_rad, in.raw_wheel,
                                      cfg.inertial.track_width_m, cfg.preintegration.max_wheel_gap_ns);
  }
  calibration.update(obs);
  return slip;
}

}  // namespace liwo
