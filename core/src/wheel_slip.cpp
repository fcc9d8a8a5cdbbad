#include "liwo/core/wheel_slip.hpp"

#include <algorithm>

#include "liwo/core/wheel_velocity_factor.hpp"

namespace liwo {
namespace {
constexpr int64_t kWheelYawMaxGapNs = 200'000'000;  // as the preintegration's wheel coverage
}  // namespace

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

std::optional<Eigen::Vector2d> wheelTravelM(std::span<const WheelSample> wheel, int64_t t0_ns, int64_t t1_ns,
                                            int64_t max_gap_ns) {
  if (t1_ns <= t0_ns) return std::nullopt;
  // The speeds at the ends, interpolated (held just beyond the data): nothing when the data do not reach them.
  const std::optional<WheelSample> w0 = wheelAt(wheel, t0_ns, max_gap_ns), w1 = wheelAt(wheel, t1_ns, max_gap_ns);
  if (!w0 || !w1) return std::nullopt;
  const auto lr = [](const WheelSample& w) { return Eigen::Vector2d(w.left_mps, w.right_mps); };
  auto it = std::lower_bound(wheel.begin(), wheel.end(), t0_ns,
                             [](const WheelSample& w, int64_t t) { return w.t_ns < t; });
  // A hole: consecutive samples further apart than max_gap_ns around any part of [t0, t1].
  for (auto j = it == wheel.begin() ? it + 1 : it; j != wheel.end(); ++j) {
    if (j->t_ns - (j - 1)->t_ns > max_gap_ns) return std::nullopt;
    if (j->t_ns >= t1_ns) break;
  }
  // Trapezoids between the ends and the samples inside.
  int64_t t = t0_ns;
  Eigen::Vector2d v = lr(*w0), integral = Eigen::Vector2d::Zero();
  for (; it != wheel.end() && it->t_ns < t1_ns; ++it) {
    if (it->t_ns <= t) continue;
    const Eigen::Vector2d vn = lr(*it);
    integral += 0.5 * (v + vn) * 1e-9 * static_cast<double>(it->t_ns - t);
    t = it->t_ns;
    v = vn;
  }
  integral += 0.5 * (v + lr(*w1)) * 1e-9 * static_cast<double>(t1_ns - t);
  return integral;
}

std::optional<double> wheelYawRad(std::span<const WheelSample> wheel, int64_t t0_ns, int64_t t1_ns,
                                  double track_width_m, int64_t max_gap_ns) {
  if (!(track_width_m > 0.0)) return std::nullopt;
  const std::optional<Eigen::Vector2d> lr = wheelTravelM(wheel, t0_ns, t1_ns, max_gap_ns);
  if (!lr) return std::nullopt;
  return ((*lr)(1) - (*lr)(0)) / track_width_m;
}

bool updateWheelSlip(WheelSlipState& state, double chi2, const WheelSlipConfig& config) {
  return updateWheelSlip(state, chi2, 0.0, config);
}

bool updateWheelSlip(WheelSlipState& state, double chi2, double yaw_chi2, const WheelSlipConfig& config) {
  if (!state.slipping) {
    if (chi2 > config.enter_chi2 || yaw_chi2 > config.yaw_enter_chi2) {
      state.slipping = true;
      state.agreeing_sweeps = 0;
    }
    return state.slipping;
  }
  state.agreeing_sweeps =
      chi2 < config.exit_chi2 && yaw_chi2 < config.yaw_exit_chi2 ? state.agreeing_sweeps + 1 : 0;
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
                              const InertialTermsConfig& inertial, const WheelSlipConfig& config,
                              const SweepYaw& yaw) {
  WheelSlipCheck out;
  out.slipping = state.slipping;
  const std::optional<WheelSample> w = wheelAt(wheel, x_end.t_ns);
  if (!w) {
    state.yaw_count = state.yaw_next = 0;  // the window must be contiguous
    return out;
  }
  const double sigma_lat = inertial.wheel_non_holonomic ? inertial.noise.wheel_lateral_sigma_mps : 0.0;
  out.evaluated = true;
  out.chi2 =
      wheelVelocityChi2(x_end, *w, gyro_end_radps, T_imu_wheel, inertial.noise.wheel_speed_sigma_mps, sigma_lat);
  const std::optional<double> wheel_yaw =
      config.yaw_test && yaw.valid
          ? wheelYawRad(wheel, yaw.t_begin_ns, yaw.t_end_ns, inertial.track_width_m, kWheelYawMaxGapNs)
          : std::nullopt;
  if (wheel_yaw) {
    const int n = std::clamp(config.yaw_window_sweeps, 1, WheelSlipConfig::kMaxYawWindow);
    state.yaw_diff_rad[static_cast<size_t>(state.yaw_next)] = *wheel_yaw - yaw.gyro_yaw_rad;
    state.yaw_next = (state.yaw_next + 1) % n;
    state.yaw_count = std::min(state.yaw_count + 1, n);
    double sum = 0.0;
    for (int i = 0; i < state.yaw_count; ++i) sum += state.yaw_diff_rad[static_cast<size_t>(i)];
    out.yaw_chi2 = sum * sum / (config.yaw_sigma_rad * config.yaw_sigma_rad);
  } else {
    state.yaw_count = state.yaw_next = 0;
  }
  out.slipping = updateWheelSlip(state, out.chi2, out.yaw_chi2, config);
  return out;
}

}  // namespace liwo
