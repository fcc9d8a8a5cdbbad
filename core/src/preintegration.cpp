#include "liwo/core/preintegration.hpp"

#include <algorithm>
#include <cmath>

#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

using Matrix18x24 = Eigen::Matrix<double, 18, 24>;

bool finite(const ImuSample& s) {
  return s.gyro_radps.allFinite() && s.acc_mps2.allFinite();
}
bool finite(const WheelSample& s) {
  return std::isfinite(s.left_mps) && std::isfinite(s.right_mps);
}

// Keeps samples strictly increasing in time and finite; everything else is counted and dropped.
template <class S>
void acceptMonotonic(std::span<const S> in, int& rejected, std::vector<S>& out) {
  out.clear();
  for (const S& s : in) {
    if (!finite(s) || (!out.empty() && s.t_ns <= out.back().t_ns)) {
      ++rejected;
      continue;
    }
    out.push_back(s);
  }
}

double fraction(int64_t t0, int64_t t1, int64_t t) {
  return static_cast<double>(t - t0) / static_cast<double>(t1 - t0);
}

// Index of the first sample with time >= t.
template <class S>
size_t lowerIndex(const std::vector<S>& v, int64_t t) {
  return static_cast<size_t>(
      std::lower_bound(v.begin(), v.end(), t, [](const S& s, int64_t x) { return s.t_ns < x; }) - v.begin());
}

ImuSample imuAt(const std::vector<ImuSample>& v, int64_t t, bool& extrapolated) {
  const size_t i = lowerIndex(v, t);
  ImuSample out;
  if (i == 0 || i == v.size()) {
    out = i == 0 ? v.front() : v.back();
    extrapolated = extrapolated || out.t_ns != t;
  } else {
    const double a = fraction(v[i - 1].t_ns, v[i].t_ns, t);
    out.acc_mps2 = (1 - a) * v[i - 1].acc_mps2 + a * v[i].acc_mps2;
    out.gyro_radps = (1 - a) * v[i - 1].gyro_radps + a * v[i].gyro_radps;
  }
  out.t_ns = t;
  return out;
}

double speedAt(const std::vector<WheelSample>& v, int64_t t) {
  if (v.empty()) return 0.0;
  const size_t i = lowerIndex(v, t);
  if (i == 0) return v.front().speedMps();
  if (i == v.size()) return v.back().speedMps();
  const double a = fraction(v[i - 1].t_ns, v[i].t_ns, t);
  return (1 - a) * v[i - 1].speedMps() + a * v[i].speedMps();
}

bool wheelCovers(const std::vector<WheelSample>& v, int64_t t0, int64_t t1, int64_t max_gap) {
  if (v.empty() || v.front().t_ns > t0 + max_gap || v.back().t_ns < t1 - max_gap) return false;
  for (size_t i = 1; i < v.size(); ++i) {
    if (v[i].t_ns < t0 || v[i - 1].t_ns > t1) continue;
    if (v[i].t_ns - v[i - 1].t_ns > max_gap) return false;
  }
  return true;
}

}  // namespace

Eigen::Vector3d PreintegratedDelta::correctedAlpha(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) const {
  return alpha + J_alpha_ba * (ba - ba_lin) + J_alpha_bg * (bg - bg_lin);
}
Eigen::Vector3d PreintegratedDelta::correctedBeta(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) const {
  return beta + J_beta_ba * (ba - ba_lin) + J_beta_bg * (bg - bg_lin);
}
Eigen::Quaterniond PreintegratedDelta::correctedGamma(const Eigen::Vector3d& bg) const {
  return (gamma * so3::expQ(J_gamma_bg * (bg - bg_lin))).normalized();
}
Eigen::Vector3d PreintegratedDelta::correctedEta(const Eigen::Vector3d& bg) const {
  return eta + J_eta_bg * (bg - bg_lin);
}

Preintegration::Preintegration(std::span<const ImuSample> imu, std::span<const WheelSample> wheel,
                               int64_t t_begin_ns, int64_t t_end_ns, const Eigen::Vector3d& ba,
                               const Eigen::Vector3d& bg, const Eigen::Isometry3d& T_imu_wheel,
                               const PreintegrationConfig& config) {
  reset(imu, wheel, t_begin_ns, t_end_ns, ba, bg, T_imu_wheel, config);
}

Preintegration::Preintegration() {
  reset({}, {}, 0, 0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Isometry3d::Identity());
}

void Preintegration::reset(std::span<const ImuSample> imu, std::span<const WheelSample> wheel, int64_t t_begin_ns,
                           int64_t t_end_ns, const Eigen::Vector3d& ba, const Eigen::Vector3d& bg,
                           const Eigen::Isometry3d& T_imu_wheel, const PreintegrationConfig& config) {
  t_begin_ns_ = t_begin_ns;
  t_end_ns_ = std::max(t_end_ns, t_begin_ns);
  T_imu_wheel_ = T_imu_wheel;
  config_ = config;
  stats_ = PreintegrationStats{};
  nodes_.clear();
  acceptMonotonic(imu, stats_.rejected_non_monotonic, imu_ok_);
  acceptMonotonic(wheel, stats_.rejected_non_monotonic, wheel_ok_);
  const std::vector<ImuSample>& imu_ok = imu_ok_;
  const std::vector<WheelSample>& wheel_ok = wheel_ok_;
  stats_.valid = !imu_ok.empty() && t_end_ns >= t_begin_ns;
  stats_.has_wheel = stats_.valid && wheelCovers(wheel_ok, t_begin_ns_, t_end_ns_, config_.max_wheel_gap_ns);
  if (!stats_.valid) {
    nodes_.push_back(Node{t_begin_ns_, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.0});
    repropagate(ba, bg);
    return;
  }
  auto push = [&](const ImuSample& s) {
    nodes_.push_back(Node{s.t_ns, s.acc_mps2, s.gyro_radps, stats_.has_wheel ? speedAt(wheel_ok, s.t_ns) : 0.0});
  };
  push(imuAt(imu_ok, t_begin_ns_, stats_.imu_extrapolated));
  for (size_t i = lowerIndex(imu_ok, t_begin_ns_ + 1); i < imu_ok.size() && imu_ok[i].t_ns < t_end_ns_; ++i) {
    push(imu_ok[i]);
  }
  if (t_end_ns_ > t_begin_ns_) push(imuAt(imu_ok, t_end_ns_, stats_.imu_extrapolated));
  stats_.imu_steps = static_cast<int>(nodes_.size()) - 1;
  for (size_t i = 1; i < nodes_.size(); ++i) {
    const int64_t step = nodes_[i].t_ns - nodes_[i - 1].t_ns;
    stats_.longest_step_ns = std::max(stats_.longest_step_ns, step);
    if (step > config_.max_imu_gap_ns) ++stats_.imu_gaps;
  }
  repropagate(ba, bg);
}

bool Preintegration::repropagateIfNeeded(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg, double ba_threshold,
                                         double bg_threshold) {
  if ((ba - delta_.ba_lin).norm() <= ba_threshold && (bg - delta_.bg_lin).norm() <= bg_threshold) return false;
  repropagate(ba, bg);
  return true;
}

void Preintegration::repropagate(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) {
  using pre::kAlpha, pre::kBeta, pre::kTheta, pre::kEta, pre::kBa, pre::kBg;
  PreintegratedDelta d;
  d.ba_lin = ba;
  d.bg_lin = bg;
  d.has_eta = stats_.has_wheel;
  d.dt_s = 1e-9 * static_cast<double>(t_end_ns_ - t_begin_ns_);
  const Eigen::Matrix3d I3 = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d R_ok = T_imu_wheel_.linear();
  const ImuWheelNoise& n = config_.noise;
  const Eigen::Vector3d wheel_var(n.wheel_speed_noise_density * n.wheel_speed_noise_density,
                                  n.wheel_lateral_noise_density * n.wheel_lateral_noise_density,
                                  n.wheel_lateral_noise_density * n.wheel_lateral_noise_density);

  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Matrix3d R0 = I3;
  Eigen::Matrix<double, 18, 6> Jb = Eigen::Matrix<double, 18, 6>::Zero();  // d(error state) / d(ba, bg at start)
  Jb.bottomRows<6>().setIdentity();
  Matrix18d P = Matrix18d::Zero();
  Matrix18d F;
  Matrix18x24 G;
  Eigen::Matrix<double, 24, 1> Q;

  for (size_t k = 0; k + 1 < nodes_.size(); ++k) {
    const Node& n0 = nodes_[k];
    const Node& n1 = nodes_[k + 1];
    const double dt = 1e-9 * static_cast<double>(n1.t_ns - n0.t_ns);
    if (dt <= 0.0) continue;
    const Eigen::Vector3d phi = (0.5 * (n0.gyro + n1.gyro) - bg) * dt;
    const Eigen::Quaterniond q1 = (q * so3::expQ(phi)).normalized();
    const Eigen::Matrix3d R1 = q1.toRotationMatrix();
    const Eigen::Matrix3d RdT = so3::exp(phi).transpose();
    const Eigen::Matrix3d Jr_dt = so3::rightJacobian(phi) * dt;
    const Eigen::Vector3d a0 = n0.acc - ba, a1 = n1.acc - ba;
    const Eigen::Vector3d a_mid = 0.5 * (R0 * a0 + R1 * a1);
    d.alpha += d.beta * dt + 0.5 * a_mid * dt * dt;
    d.beta += a_mid * dt;
    const Eigen::Vector3d w0 = R_ok * Eigen::Vector3d(n0.speed_mps, 0, 0);
    const Eigen::Vector3d w1 = R_ok * Eigen::Vector3d(n1.speed_mps, 0, 0);
    if (d.has_eta) d.eta += 0.5 * dt * (R0 * w0 + R1 * w1);

    // Error-state transition of this midpoint step (derivation in docs/estimator-math.md).
    const Eigen::Matrix3d R1a1 = R1 * so3::hat(a1);
    const Eigen::Matrix3d A_theta = -0.5 * (R0 * so3::hat(a0) + R1a1 * RdT);
    const Eigen::Matrix3d A_ba = -0.5 * (R0 + R1);
    const Eigen::Matrix3d A_bg = 0.5 * R1a1 * Jr_dt;
    F.setIdentity();
    F.block<3, 3>(kAlpha, kBeta) = dt * I3;
    F.block<3, 3>(kAlpha, kTheta) = 0.5 * dt * dt * A_theta;
    F.block<3, 3>(kAlpha, kBa) = 0.5 * dt * dt * A_ba;
    F.block<3, 3>(kAlpha, kBg) = 0.5 * dt * dt * A_bg;
    F.block<3, 3>(kBeta, kTheta) = dt * A_theta;
    F.block<3, 3>(kBeta, kBa) = dt * A_ba;
    F.block<3, 3>(kBeta, kBg) = dt * A_bg;
    F.block<3, 3>(kTheta, kTheta) = RdT;
    F.block<3, 3>(kTheta, kBg) = -Jr_dt;
    if (d.has_eta) {
      const Eigen::Matrix3d R1w1 = R1 * so3::hat(w1);
      F.block<3, 3>(kEta, kTheta) = -0.5 * dt * (R0 * so3::hat(w0) + R1w1 * RdT);
      F.block<3, 3>(kEta, kBg) = 0.5 * dt * R1w1 * Jr_dt;
    }
    Jb = F * Jb;

    if (config_.compute_covariance) {
      // Columns: n_a0 0, n_g0 3, n_a1 6, n_g1 9, n_v0 12, n_v1 15, n_ba 18, n_bg 21.
      G.setZero();
      const Eigen::Matrix3d B_ng = 0.25 * R1a1 * Jr_dt;
      for (int c : {0, 6}) {
        const Eigen::Matrix3d B = -0.5 * (c == 0 ? R0 : R1);
        G.block<3, 3>(kAlpha, c) = 0.5 * dt * dt * B;
        G.block<3, 3>(kBeta, c) = dt * B;
      }
      for (int c : {3, 9}) {
        G.block<3, 3>(kAlpha, c) = 0.5 * dt * dt * B_ng;
        G.block<3, 3>(kBeta, c) = dt * B_ng;
        G.block<3, 3>(kTheta, c) = -0.5 * Jr_dt;
        if (d.has_eta) G.block<3, 3>(kEta, c) = 0.25 * dt * R1 * so3::hat(w1) * Jr_dt;
      }
      if (d.has_eta) {
        G.block<3, 3>(kEta, 12) = 0.5 * dt * R0 * R_ok;
        G.block<3, 3>(kEta, 15) = 0.5 * dt * R1 * R_ok;
      }
      G.block<3, 3>(kBa, 18) = I3;
      G.block<3, 3>(kBg, 21) = I3;
      // End-sample noises carry twice the white-noise variance so that their midpoint average has the
      // continuous-time variance sigma^2/dt (consecutive steps share a sample; see docs).
      Q << Eigen::Vector3d::Constant(2 * n.acc_noise_density * n.acc_noise_density / dt),
          Eigen::Vector3d::Constant(2 * n.gyro_noise_density * n.gyro_noise_density / dt),
          Eigen::Vector3d::Constant(2 * n.acc_noise_density * n.acc_noise_density / dt),
          Eigen::Vector3d::Constant(2 * n.gyro_noise_density * n.gyro_noise_density / dt), 2 * wheel_var / dt,
          2 * wheel_var / dt, Eigen::Vector3d::Constant(n.acc_bias_rw * n.acc_bias_rw * dt),
          Eigen::Vector3d::Constant(n.gyro_bias_rw * n.gyro_bias_rw * dt);
      // Bias rows of F are [0 I] and of G only pick the random walks: propagate the 12 motion rows densely.
      const Eigen::Matrix<double, 12, 18> T = F.topRows<12>();
      const Eigen::Matrix<double, 12, 18> Gt = G.topLeftCorner<12, 18>();
      const Eigen::Matrix<double, 12, 18> TP = T * P;
      Matrix18d Pn;
      Pn.topLeftCorner<12, 12>() = TP * T.transpose() + Gt * Q.head<18>().asDiagonal() * Gt.transpose();
      Pn.topRightCorner<12, 6>() = TP.rightCols<6>();
      Pn.bottomLeftCorner<6, 12>() = Pn.topRightCorner<12, 6>().transpose();
      Pn.bottomRightCorner<6, 6>() = P.bottomRightCorner<6, 6>();
      Pn.bottomRightCorner<6, 6>().diagonal() += Q.tail<6>();
      P = Pn;
    }
    q = q1;
    R0 = R1;
  }
  d.gamma = q;
  d.J_alpha_ba = Jb.block<3, 3>(kAlpha, 0);
  d.J_alpha_bg = Jb.block<3, 3>(kAlpha, 3);
  d.J_beta_ba = Jb.block<3, 3>(kBeta, 0);
  d.J_beta_bg = Jb.block<3, 3>(kBeta, 3);
  d.J_gamma_bg = Jb.block<3, 3>(kTheta, 3);
  d.J_eta_bg = Jb.block<3, 3>(kEta, 3);
  d.covariance = 0.5 * (P + P.transpose());
  delta_ = d;
}

}  // namespace liwo
