#include "liwo/core/wheel_calibration.hpp"

#include <algorithm>
#include <cmath>

namespace liwo {

Eigen::Vector2d predictWheelObservation(const WheelScale& x, const WheelCalibrationObservation& obs,
                                        Eigen::Matrix<double, 2, 3>* H) {
  const double L = obs.left_int_m, R = obs.right_int_m, B = obs.track_width_m;
  const double turn = (x.right * R - x.left * L) / B;
  if (H) *H << 0.5 * L, 0.5 * R, 0.0, -x.track * L / B, x.track * R / B, turn;
  return {0.5 * (x.left * L + x.right * R), x.track * turn};
}

WheelCalibration::WheelCalibration(const WheelCalibrationConfig& cfg) : cfg_(cfg) {
  P_ =
      Eigen::Vector3d(cfg.prior_sigma_scale * cfg.prior_sigma_scale, cfg.prior_sigma_scale * cfg.prior_sigma_scale,
                      cfg.prior_sigma_track * cfg.prior_sigma_track)
          .asDiagonal();
}

bool WheelCalibration::converged() const {
  const double s2 = cfg_.converged_sigma * cfg_.converged_sigma;
  return updates_ > 0 && P_(0, 0) < s2 && P_(1, 1) < s2 &&
         P_(2, 2) < cfg_.converged_sigma_track * cfg_.converged_sigma_track;
}

bool WheelCalibration::update(const WheelCalibrationObservation& obs) {
  if (!cfg_.enabled) return false;
  const double L = obs.left_int_m, R = obs.right_int_m;
  if (!obs.valid || !(obs.track_width_m > 0.0) || !std::isfinite(obs.travel_m) || !std::isfinite(obs.yaw_rad) ||
      !std::isfinite(L) || !std::isfinite(R) || 0.5 * std::abs(L + R) < cfg_.min_travel_m) {
    window_count_ = 0;
    return false;
  }
  if (window_count_ == 0) {
    window_ = obs;
  } else {
    window_.t_ns = obs.t_ns;
    window_.travel_m += obs.travel_m;
    window_.yaw_rad += obs.yaw_rad;
    window_.left_int_m += L;
    window_.right_int_m += R;
  }
  if (++window_count_ >= std::max(1, cfg_.window_sweeps)) {
    correct(window_);
    window_count_ = 0;
  }
  return true;
}

void WheelCalibration::correct(const WheelCalibrationObservation& w) {
  if (have_t_ && w.t_ns > t_ns_) {  // random walk over the time since the last update
    const double dt_s = 1e-9 * static_cast<double>(w.t_ns - t_ns_);
    P_.diagonal().array() += cfg_.random_walk_per_sqrt_s * cfg_.random_walk_per_sqrt_s * dt_s;
  }
  t_ns_ = std::max(t_ns_, w.t_ns);
  have_t_ = true;
  Eigen::Matrix<double, 2, 3> H;
  const Eigen::Vector2d h = predictWheelObservation(scale_, w, &H);
  const Eigen::Vector2d nu = Eigen::Vector2d(w.travel_m, w.yaw_rad) - h;
  const Eigen::Matrix2d Rn = Eigen::Vector2d(cfg_.displacement_sigma_m * cfg_.displacement_sigma_m,
                                             cfg_.yaw_sigma_rad * cfg_.yaw_sigma_rad)
                                 .asDiagonal();
  const Eigen::Matrix2d S = H * P_ * H.transpose() + Rn;
  const Eigen::Matrix2d S_inv = S.inverse();
  if (!S_inv.allFinite() || nu.dot(S_inv * nu) > cfg_.gate_sigmas * cfg_.gate_sigmas) {
    ++refused_;
    return;
  }
  const Eigen::Matrix<double, 3, 2> K = P_ * H.transpose() * S_inv;
  const Eigen::Vector3d dx = K * nu;
  scale_.left += dx(0);
  scale_.right += dx(1);
  scale_.track += dx(2);
  // Joseph form: stays symmetric positive definite over thousands of updates.
  const Eigen::Matrix3d IKH = Eigen::Matrix3d::Identity() - K * H;
  P_ = IKH * P_ * IKH.transpose() + K * Rn * K.transpose();
  ++updates_;
}

}  // namespace liwo
