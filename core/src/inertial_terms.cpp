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
  if (!std::isfinite(out.left_mps) || !std::isfinite(out.right_mps)) return std::nullopt;
  return out;
}

InertialTermsReport addInertialWheelResiduals(ceres::Problem& problem, StateBlocks& begin, StateBlocks& end,
                                              const NavState& prev_end, Preintegration* preint,
                                              const std::optional<WheelSample>& wheel_begin,
                                              const std::optional<WheelSample>& wheel_end, Mode mode,
                                              const InertialTermsConfig& config,
                                              const Matrix15d* consistency_covariance) {
  InertialTermsReport rep;
  setQuaternionManifold(problem, begin.q);
  setQuaternionManifold(problem, end.q);

  const Matrix15d& cov = consistency_covariance ? *consistency_covariance : config.consistency_covariance;
  problem.AddResidualBlock(new ConsistencyFactor(prev_end, cov), nullptr, begin.p, begin.q, begin.v, begin.ba,
                           begin.bg);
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
    auto* f = new ImuOdometerFactor(preint->delta(), config.gravity_w, t_ok, want_eta);
    rep.eta = f->usesEta();
    if (want_eta && !rep.eta) appendReason(rep.skipped, "eta: wheel data does not cover the sweep");
    problem.AddResidualBlock(f, huberOrNull(config.imu_huber_chi), begin.p, begin.q, begin.v, begin.ba, begin.bg,
                             end.p, end.q, end.v, end.ba, end.bg);
    rep.imu = true;
    ++rep.residual_blocks;
  } else {
    appendReason(rep.skipped, "imu: no valid preintegration");
  }
  if (!usesWheel(mode)) return rep;

  const double sigma_lat = config.wheel_non_holonomic ? config.noise.wheel_lateral_sigma_mps : 0.0;
  struct Side {
    StateBlocks& x;
    const std::optional<WheelSample>& w;
    bool* vel_flag;
    bool* yaw_flag;
    bool at_begin;
  };
  for (const Side& s : {Side{begin, wheel_begin, &rep.wheel_begin, &rep.yaw_rate_begin, true},
                        Side{end, wheel_end, &rep.wheel_end, &rep.yaw_rate_end, false}}) {
    if (!s.w) {
      appendReason(rep.skipped, s.at_begin ? "wheel: no sample at begin" : "wheel: no sample at end");
      continue;
    }
    // Without IMU data the lever-arm rate term uses w = 0 (gyro := current bias estimate).
    const Eigen::Vector3d gyro = have_imu ? (s.at_begin ? preint->gyroAtBegin() : preint->gyroAtEnd())
                                          : Eigen::Map<const Eigen::Vector3d>(s.x.bg).eval();
    problem.AddResidualBlock(
        new WheelVelocityFactor(s.w->speedMps(), gyro, T_ok, config.noise.wheel_speed_sigma_mps, sigma_lat),
        huberOrNull(config.wheel_huber_sigmas), s.x.q, s.x.v, s.x.bg);
    *s.vel_flag = true;
    ++rep.residual_blocks;
    if (config.use_yaw_rate && have_imu && config.track_width_m > 0.0) {
      problem.AddResidualBlock(
          new WheelYawRateFactor(*s.w, config.track_width_m, gyro, T_ok, config.noise.wheel_yaw_rate_sigma_radps),
          huberOrNull(config.wheel_huber_sigmas), s.x.bg);
      *s.yaw_flag = true;
      ++rep.residual_blocks;
    }
  }
  return rep;
}

}  // namespace liwo
