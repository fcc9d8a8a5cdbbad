#include "liwo/core/wheel_slip.hpp"

#include "liwo/core/wheel_velocity_factor.hpp"

namespace liwo {

double wheelVelocityChi2(const NavState& x, const WheelSample& wheel, const Eigen::Vector3d& gyro_radps,
                         const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps,
                         double sigma_lateral_mps) {
  // The same residual the solver uses, so the test and the factor can never disagree on conventions.
  // One factor per thread, reset per call: constructing a Ceres cost function allocates (issue #6).
  thread_local WheelVelocityFactor f(0.0, Eigen::Vector3d::Zero(), Eigen::Isometry3d::Identity(), 1.0, 1.0);
  f.reset(wheel.speedMps(), gyro_radps, T_imu_wheel, sigma_forward_mps, sigma_lateral_mps);
  const Eigen::Vector4d q(x.q.x(), x.q.y(), x.q.z(), x.q.w());
  const double* params[3] = {q.data(), x.v.data(), x.bg.data()};
  Eigen::Vector3d r;
  if (!f.Evaluate(params, r.data(), nullptr) || !r.allFinite()) return 0.0;
  return r.squaredNorm();
}

bool updateWheelSlip(WheelSlipState& state, double chi2, const WheelSlipConfig& config) {
  if (!state.slipping) {
    if (chi2 > config.enter_chi2) {
      state.slipping = true;
      state.agreeing_sweeps = 0;
    }
    return state.slipping;
  }
  state.agreeing_sweeps = chi2 < config.exit_chi2 ? state.agreeing_sweeps + 1 : 0;
  if (state.agreeing_sweeps >= config.exit_sweeps) {
    state.slipping = false;
    state.agreeing_sweeps = 0;
  }
  return state.slipping;
}

Mode wheelTermsMode(Mode mode, const WheelSlipState& state, const WheelSlipConfig& config) {
  return usesWheel(mode) && config.enabled && state.slipping ? Mode::kLio : mode;
}

WheelSlipCheck checkWheelSlip(WheelSlipState& state, const NavState& x_end, std::span<const WheelSample> wheel,
                              const Eigen::Vector3d& gyro_end_radps, const Eigen::Isometry3d& T_imu_wheel,
                              const InertialTermsConfig& inertial, const WheelSlipConfig& config) {
  WheelSlipCheck out;
  out.slipping = state.slipping;
  const std::optional<WheelSample> w = wheelAt(wheel, x_end.t_ns);
  if (!w) return out;
  const double sigma_lat = inertial.wheel_non_holonomic ? inertial.noise.wheel_lateral_sigma_mps : 0.0;
  out.evaluated = true;
  out.chi2 =
      wheelVelocityChi2(x_end, *w, gyro_end_radps, T_imu_wheel, inertial.noise.wheel_speed_sigma_mps, sigma_lat);
  out.slipping = updateWheelSlip(state, out.chi2, config);
  return out;
}

}  // namespace liwo
