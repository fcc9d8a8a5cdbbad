#include "liwo/tools/sim_wheel.hpp"

#include <cmath>
#include <numbers>

namespace liwo::sim {

void WheelSimulator::groundSpeeds(const TrajectorySample& s, double& left_mps, double& right_mps) const {
  const Eigen::Vector3d v_body = s.R.transpose() * s.v;
  const Eigen::Vector3d half(0.0, 0.5 * cfg_.track_width_m, 0.0);
  const Eigen::Vector3d fwd = cfg_.T_imu_wheel.rotation().col(0);  // wheel frame x in the IMU frame
  const Eigen::Vector3d r_left = cfg_.T_imu_wheel * half, r_right = cfg_.T_imu_wheel * (-half);
  left_mps = (v_body + s.omega_body.cross(r_left)).dot(fwd);
  right_mps = (v_body + s.omega_body.cross(r_right)).dot(fwd);
}

double WheelSimulator::slipRatio(double t_s, bool left) const {
  double ratio = 0.0;
  for (const SlipEvent& e : cfg_.slips)
    if (t_s >= e.t_begin_s && t_s < e.t_end_s && (left ? e.left : e.right)) ratio = e.ratio;
  return ratio;
}

double WheelSimulator::revRate(double ground_mps, double t_s, bool left) const {
  const double radius = 0.5 * cfg_.diameter_m * (1.0 + (left ? cfg_.radius_error_left : cfg_.radius_error_right));
  return ground_mps * (1.0 + slipRatio(t_s, left)) / (2.0 * std::numbers::pi * radius);
}

void WheelSimulator::advance(const TrajectorySample& s) {
  double l = 0.0, r = 0.0;
  groundSpeeds(s, l, r);
  state_.left_ground_mps = l;
  state_.right_ground_mps = r;
  const double rl = revRate(l, s.t_s, true), rr = revRate(r, s.t_s, false);
  if (started_) {
    const double dt = s.t_s - t_prev_;
    state_.left_rev += 0.5 * (rl + rate_l_prev_) * dt;
    state_.right_rev += 0.5 * (rr + rate_r_prev_) * dt;
  }
  started_ = true;
  t_prev_ = s.t_s;
  rate_l_prev_ = rl;
  rate_r_prev_ = rr;
}

uint64_t WheelSimulator::wrap(double rev, uint64_t modulo) const {
  const auto ticks = static_cast<int64_t>(std::floor(rev * cfg_.ticks_per_rev));
  const auto m = static_cast<int64_t>(modulo);
  return static_cast<uint64_t>(((ticks % m) + m) % m);
}

}  // namespace liwo::sim
