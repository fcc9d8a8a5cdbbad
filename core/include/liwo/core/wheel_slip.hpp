#pragma once
// Wheel slip and skid detection (issue 8). After each liwo sweep the wheel-velocity residual (eq. 12) is evaluated
// at the optimum and whitened by the wheel's own noise; its squared norm is chi-square distributed with 3 degrees
// of freedom while the wheels roll without slipping. Above enter_chi2 the wheel is declared slipping, and the next
// sweeps are solved without any wheel term (no eta rows, no wheel velocity, no yaw rate: plain LIO) until the
// wheel agrees again (below exit_chi2) for exit_sweeps sweeps in a row. The test keeps running while the wheel is
// out of the problem, so the residual then is a true innovation against the IMU/LiDAR solution. A second test
// compares the wheels' yaw with the gyro's over a few sweeps (yaw_* below): it catches one wheel slipping, which
// barely moves the mean speed.
#include <array>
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
  // Yaw test: the wheels' yaw angle over the last yaw_window_sweeps sweeps (integral of (v_r - v_l) / track)
  // against the gyro's (bias-corrected, about the wheel z axis). One wheel slipping shows in the yaw long before
  // it shows in the mean speed: 15 % on one wheel at 4 m/s is 0.3 m/s of mean speed (chi2 ~36 above) but
  // 0.11 rad of yaw in 0.3 s. The yaw needs no LiDAR, so a LiDAR-weak solution (corridor) cannot look like a slip.
  // yaw_sigma_rad: pulse quantisation, about one tick per wheel over the window (2.1 cm / 1.6 m ~ 0.013 rad).
  bool yaw_test = true;
  double yaw_sigma_rad = 0.013;
  // 7 sigma: 0.092 rad over the window. The largest no-slip value on the simulated suite was 21 (corridor, where
  // the gyro-bias estimate wanders); a 15 % one-wheel slip at 4 m/s reaches 75 in its third sweep.
  double yaw_enter_chi2 = 50.0;
  double yaw_exit_chi2 = 16.0;
  int yaw_window_sweeps = 3;  // 1..kMaxYawWindow
  static constexpr int kMaxYawWindow = 16;
};

struct WheelSlipState {
  bool slipping = false;
  int agreeing_sweeps = 0;  // consecutive sweeps below exit_chi2 while slipping
  // Per-sweep (wheel yaw - gyro yaw) in rad, newest at yaw_next - 1; a sweep without wheel coverage clears it.
  std::array<double, WheelSlipConfig::kMaxYawWindow> yaw_diff_rad{};
  int yaw_count = 0, yaw_next = 0;
};

// The sweep's yaw seen by both sensors, for the yaw test: gyro_yaw_rad from the preintegrated rotation at the
// solved gyro bias (about the wheel frame's z axis), the wheel yaw integrated from the samples over [t0, t1].
struct SweepYaw {
  int64_t t_begin_ns = 0, t_end_ns = 0;
  double gyro_yaw_rad = 0.0;
  bool valid = false;
};

struct WheelSlipCheck {
  bool evaluated = false;  // a wheel sample covered the sweep end
  double chi2 = 0.0;       // squared whitened wheel-velocity residual at the end state
  double yaw_chi2 = 0.0;   // squared whitened yaw disagreement over the window (0: not evaluated)
  bool slipping = false;   // the state after this sweep's update
};

// Integrals of the left and right wheel speeds over [t0_ns, t1_ns] in metres (samples linearly interpolated), or
// nothing when the samples do not cover the interval to within max_gap_ns.
std::optional<Eigen::Vector2d> wheelTravelM(std::span<const WheelSample> wheel, int64_t t0_ns, int64_t t1_ns,
                                            int64_t max_gap_ns);

// Integral of (right - left) / track_width_m over [t0_ns, t1_ns] (samples linearly interpolated), or nothing when
// the samples do not cover the interval to within max_gap_ns.
std::optional<double> wheelYawRad(std::span<const WheelSample> wheel, int64_t t0_ns, int64_t t1_ns,
                                  double track_width_m, int64_t max_gap_ns);

// Squared norm of the whitened wheel-velocity residual of `x` (WheelVelocityFactor: forward speed and, with
// sigma_lateral_mps > 0, the two non-holonomic rows). gyro_radps is the raw gyro at x's time.
double wheelVelocityChi2(const NavState& x, const WheelSample& wheel, const Eigen::Vector3d& gyro_radps,
                         const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps, double sigma_lateral_mps);

// Hysteresis: enter on chi2 > enter_chi2; leave after exit_sweeps consecutive chi2 < exit_chi2. Returns slipping.
bool updateWheelSlip(WheelSlipState& state, double chi2, const WheelSlipConfig& config);
// The same with the yaw test: enter when either statistic is above its enter threshold, agree when both are below
// their exit thresholds.
bool updateWheelSlip(WheelSlipState& state, double chi2, double yaw_chi2, const WheelSlipConfig& config);

// The mode whose residuals this sweep gets: liwo drops to lio while the wheel slips (and slip handling is on).
Mode wheelTermsMode(Mode mode, const WheelSlipState& state, const WheelSlipConfig& config);

// The whole post-solve step of one liwo sweep: wheel sample at the end state's time, chi2, the yaw window (when
// `yaw` is valid and the yaw test on), hysteresis update. Leaves the state untouched (evaluated = false) when no
// wheel sample covers x_end.t_ns.
WheelSlipCheck checkWheelSlip(WheelSlipState& state, const NavState& x_end, std::span<const WheelSample> wheel,
                              const Eigen::Vector3d& gyro_end_radps, const Eigen::Isometry3d& T_imu_wheel,
                              const InertialTermsConfig& inertial, const WheelSlipConfig& config,
                              const SweepYaw& yaw = {});

}  // namespace liwo
