#include "liwo/core/inertial_terms.hpp"

#include <ceres/loss_function.h>

#include <algorithm>

#include "liwo/core/imu_odometer_factor.hpp"
#include "liwo/core/wheel_velocity_factor.hpp"
#include "liwo/core/wheel_yaw_rate_factor.hpp"

namespace liwo {
namespace {

ceres::LossFunction* huberOrNull(double threshold) {
  return threshold > 0.0 ? new ceres::HuberLoss(threshold) : nullptr;
}

void appendReason(std::string& s, const char* why) {
  if (!s.empty()) s += "; ";
  s += why;
}

}  // namespace

void setQuaternionManifold(ceres::Problem& problem, double* q) {
  if (!problem.HasParameterBlock(q)) {
    problem.AddParameterBlock(q, 4, new RightQuaternionManifold);
  } else if (problem.GetManifold(q) == nullptr) {
    problem.SetManifold(q, new RightQuaternionManifold);
  }
}

std::optional<WheelSample> wheelAt(std::span<const WheelSample> wheel, int64_t t_ns, int64_t max_gap_ns) {
  if (wheel.empty()) return std::nullopt;
  const auto it = std::lower_bound(wheel.begin(), wheel.end(), t_ns,
                                   [](const WheelSample& s, int64_t t) { return s.t_ns < t; });
  WheelSample out;
  out.t_ns = t_ns;
  if (it == wheel.begin() || it == wheel.end()) {
    const WheelSample& edge = it == wheel.begin() ? wheel.front() : wheel.back();
    if (std::abs(edge.t_ns - t_ns) > max_gap_ns) return std::nullopt;
    out.left_mps = edge.left_mps;
    out.right_mps = edge.right_mps;
    out.resolution_mps = edge.resolution_mps;
    return out;
  }
  const WheelSample& a = *(it - 1);
  const WheelSample& b = *it;
  if (b.t_ns - a.t_ns > 2 * max_gap_ns || (t_ns - a.t_ns > max_gap_ns && b.t_ns - t_ns > max_gap_ns)) {
    return std::nullopt;
  }
  const double f = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  out.left_mps = (1 - f) * a.left_mps + f * b.left_mps;
  out.right_mps = (1 - f) * a.right_mps + f * b.right_mps;
  out.resolution_mps = std::max(a.resolution_mps, b.resolution_mps);
  if (!std::isfinite(out.left_mps) || !std::isfinite(out.right_mps)) return std::nullopt;
  return out;
}

InertialTermsReport addInertialWheelTerms(InertialTermSink& sink, const StateBlocks& begin, const StateBlocks& end,
                                          const NavState& prev_end, Preintegration* preint,
                                          const std::optional<WheelSample>& wheel_begin,
                                          const std::optional<WheelSample>& wheel_end, Mode mode,
                                          const InertialTermsConfig& config,
                                          const Matrix15d* consistency_covariance) {
  InertialTermsReport rep;
  const Matrix15d& cov = consistency_covariance ? *consistency_covariance : config.consistency_covariance;
  sink.consistency(prev_end, cov);
  rep.consistency = true;
  ++rep.residual_blocks;
  if (mode == Mode::kLidar) return rep;

  const bool have_imu = preint != nullptr && preint->stats().valid;
  // The preintegration's extrinsic is the one eta was integrated with: it wins over the config's.
  const Eigen::Isometry3d& T_ok = preint ? preint->T_imu_wheel() : config.T_imu_wheel;
  const Eigen::Vector3d t_ok = T_ok.translation();
  if (have_imu) {
    rep.repropagated = preint->repropagateIfNeeded(
        Eigen::Map<const Eigen::Vector3d>(begin.ba), Eigen::Map<const Eigen::Vector3d>(begin.bg),
        config.repropagate_ba_threshold, config.repropagate_bg_threshold);
    const bool want_eta = usesWheel(mode);
    rep.eta = sink.imu(preint->delta(), config.gravity_w, t_ok, want_eta, config.imu_huber_chi);
    if (want_eta && !rep.eta) appendReason(rep.skipped, "eta: wheel data does not cover the sweep");
    rep.imu = true;
    ++rep.residual_blocks;
  } else {
    appendReason(rep.skipped, "imu: no valid preintegration");
  }
  if (!usesWheel(mode)) return rep;

  const double sigma_lat = config.wheel_non_holonomic ? config.noise.wheel_lateral_sigma_mps : 0.0;
  for (const bool at_begin : {true, false}) {
    const std::optional<WheelSample>& w = at_begin ? wheel_begin : wheel_end;
    if (!w) {
      appendReason(rep.skipped, at_begin ? "wheel: no sample at begin" : "wheel: no sample at end");
      continue;
    }
    // Without IMU data the lever-arm rate term uses w = 0 (gyro := current bias estimate).
    const Eigen::Vector3d gyro = have_imu ? (at_begin ? preint->gyroAtBegin() : preint->gyroAtEnd())
                                          : Eigen::Map<const Eigen::Vector3d>(at_begin ? begin.bg : end.bg).eval();
    sink.wheelVelocity(at_begin, w->speedMps(), gyro, T_ok, wheelSpeedSigmaMps(config.noise, *w), sigma_lat,
                       config.wheel_huber_sigmas);
    (at_begin ? rep.wheel_begin : rep.wheel_end) = true;
    ++rep.residual_blocks;
    if (config.use_yaw_rate && have_imu && config.track_width_m > 0.0) {
      sink.yawRate(at_begin, *w, config.track_width_m, gyro, T_ok,
                   wheelYawRateSigmaRadps(config.noise, *w, config.track_width_m), config.wheel_huber_sigmas);
      (at_begin ? rep.yaw_rate_begin : rep.yaw_rate_end) = true;
      ++rep.residual_blocks;
    }
  }
  return rep;
}

namespace {

// Adds each term as a new Ceres residual block over the state blocks it depends on.
class CeresSink final : public InertialTermSink {
 public:
  CeresSink(ceres::Problem& problem, StateBlocks& begin, StateBlocks& end)
      : problem_(problem), b_(begin), e_(end) {}
  void consistency(const NavState& prev_end, const Matrix15d& covariance) override {
    problem_.AddResidualBlock(new ConsistencyFactor(prev_end, covariance), nullptr, b_.p, b_.q, b_.v, b_.ba,
                              b_.bg);
  }
  bool imu(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w, const Eigen::Vector3d& t_ok,
           bool want_eta, double huber) override {
    auto* f = new ImuOdometerFactor(delta, gravity_w, t_ok, want_eta);
    problem_.AddResidualBlock(f, huberOrNull(huber), b_.p, b_.q, b_.v, b_.ba, b_.bg, e_.p, e_.q, e_.v, e_.ba,
                              e_.bg);
    return f->usesEta();
  }
  void wheelVelocity(bool at_begin, double speed_mps, const Eigen::Vector3d& gyro_radps,
                     const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps, double sigma_lateral_mps,
                     double huber) override {
    StateBlocks& x = at_begin ? b_ : e_;
    problem_.AddResidualBlock(
        new WheelVelocityFactor(speed_mps, gyro_radps, T_imu_wheel, sigma_forward_mps, sigma_lateral_mps),
        huberOrNull(huber), x.q, x.v, x.bg);
  }
  void yawRate(bool at_begin, const WheelSample& wheel, double track_width_m, const Eigen::Vector3d& gyro_radps,
               const Eigen::Isometry3d& T_imu_wheel, double sigma_radps, double huber) override {
    StateBlocks& x = at_begin ? b_ : e_;
    problem_.AddResidualBlock(new WheelYawRateFactor(wheel, track_width_m, gyro_radps, T_imu_wheel, sigma_radps),
                              huberOrNull(huber), x.bg);
  }

 private:
  ceres::Problem& problem_;
  StateBlocks& b_;
  StateBlocks& e_;
};

}  // namespace

InertialTermsReport addInertialWheelResiduals(ceres::Problem& problem, StateBlocks& begin, StateBlocks& end,
                                              const NavState& prev_end, Preintegration* preint,
                                              const std::optional<WheelSample>& wheel_begin,
                                              const std::optional<WheelSample>& wheel_end, Mode mode,
                                              const InertialTermsConfig& config,
                                              const Matrix15d* consistency_covariance) {
  setQuaternionManifold(problem, begin.q);
  setQuaternionManifold(problem, end.q);
  CeresSink sink(problem, begin, end);
  return addInertialWheelTerms(sink, begin, end, prev_end, preint, wheel_begin, wheel_end, mode, config,
                               consistency_covariance);
}

}  // namespace liwo
