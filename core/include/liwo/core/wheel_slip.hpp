#pragma once
// Wheel slip and skid detection (issue 8). After each liwo sweep the wheel-velocity residual (eq. 12) is evaluated
// at the optimum and whitened by the wheel's own noise; its squared norm is chi-square distributed with 3 degrees
// of freedom while the wheels roll without slipping. Above enter_chi2 the wheel is declared slipping, and the next
// sweeps are solved without any wheel term (no eta rows, no wheel velocity, no yaw rate: plain LIO) until the
// wheel agrees again (below exit_chi2) for exit_sweeps sweeps in a row. The test keeps running while the wheel is
// out of the problem, so the residual then is a true innovation against the IMU/LiDAR solution.
#include <cstdint>
#include <optional>
#include <span>

#include "liwo/core/inertial_terms.hpp"
#include "liwo/core/mode.hpp"
#include "liwo/core/types.hpp"

namespace liwo {

struct WheelSlipConfig {
  // The thresholds are far above the chi-square(3) quantiles (16.3 at p = 0.001) because wheel speeds from pulse
  // counts are quantised well beyond wheel_speed_sigma_mps: on the simulator's 96-tick, 50 Hz encoders the
  // no-slip chi2 has p99 ~ 50. 300 is 0.87 m/s of disagreement at sigma 0.05 m/s; a lock-up at 5 m/s is ~10^4.
  bool enabled = true;  // false: the wheel terms are always used (the chi-square is still reported)
  double enter_chi2 = 300.0;
  double exit_chi2 = 50.0;
  int exit_sweeps = 3;  // consecutive agreeing sweeps before the wheel is trusted again
};

struct WheelSlipState {
  bool slipping = false;
  int agreeing_sweeps = 0;  // consecutive sweeps below exit_chi2 while slipping
};

struct WheelSlipCheck {
  bool evaluated = false;  // a wheel sample covered the sweep end
  double chi2 = 0.0;       // squared whitened wheel-velocity residual at the end state
  bool slipping = false;   // the state after this sweep's update
};

// Squared norm of the whitened wheel-velocity residual of `x` (WheelVelocityFactor: forward speed and, with
// sigma_lateral_mps > 0, the two non-holonomic rows). gyro_radps is the raw gyro at x's time.
double wheelVelocityChi2(const NavState& x, const WheelSample& wheel, const Eigen::Vector3d& gyro_radps,
                         const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps, double sigma_lateral_mps);

// Hysteresis: enter on chi2 > enter_chi2; leave after exit_sweeps consecutive chi2 < exit_chi2. Returns slipping.
bool updateWheelSlip(WheelSlipState& state, double chi2, const WheelSlipConfig& config);

// The mode whose residuals this sweep gets: liwo drops to lio while the wheel slips (and slip handling is on).
Mode wheelTermsMode(Mode mode, const WheelSlipState& state, const WheelSlipConfig& config);

// The whole post-solve step of one liwo sweep: wheel sample at the end state's time, chi2, hysteresis update.
// Leaves the state untouched (evaluated = false) when no wheel sample covers x_end.t_ns.
WheelSlipCheck checkWheelSlip(WheelSlipState& state, const NavState& x_end, std::span<const WheelSample> wheel,
                              const Eigen::Vector3d& gyro_end_radps, const Eigen::Isometry3d& T_imu_wheel,
                              const InertialTermsConfig& inertial, const WheelSlipConfig& config);

}  // namespace liwo
