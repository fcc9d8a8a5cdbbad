#include "liwo/core/prediction.hpp"

#include "liwo/core/so3.hpp"

namespace liwo {

NavState predictEnd(const NavState& prev_end, const Preintegration& preint, const Eigen::Vector3d& gravity_w,
                    bool use_wheel) {
  NavState x = prev_end;
  x.t_ns = preint.tEndNs();
  const PreintegratedDelta& d = preint.delta();
  const double dt = d.dt_s;
  if (!preint.stats().valid) {  // no IMU: constant velocity, constant attitude
    x.p = prev_end.p + prev_end.v * dt;
    return x;
  }
  const Eigen::Matrix3d R_b = prev_end.q.normalized().toRotationMatrix();
  x.q = (prev_end.q.normalized() * d.correctedGamma(prev_end.bg)).normalized();
  if (use_wheel && d.has_eta) {
    const Eigen::Matrix3d R_e = x.q.toRotationMatrix();
    const Eigen::Vector3d t_ok = preint.T_imu_wheel().translation();
    const Eigen::Matrix3d R_ok = preint.T_imu_wheel().linear();
    x.p = prev_end.p + R_b * (d.correctedEta(prev_end.bg) + t_ok) - R_e * t_ok;
    const Eigen::Vector3d w_e = preint.gyroAtEnd() - prev_end.bg;
    x.v = R_e * (R_ok * Eigen::Vector3d(preint.wheelSpeedAtEnd(), 0, 0) - w_e.cross(t_ok));
  } else {
    x.p = prev_end.p + prev_end.v * dt + 0.5 * gravity_w * dt * dt +
          R_b * d.correctedAlpha(prev_end.ba, prev_end.bg);
    x.v = prev_end.v + gravity_w * dt + R_b * d.correctedBeta(prev_end.ba, prev_end.bg);
  }
  return x;
}

SweepState predictSweep(const NavState& prev_end, const Preintegration& preint, const Eigen::Vector3d& gravity_w,
                        bool use_wheel) {
  SweepState s;
  s.begin = prev_end;
  s.end = predictEnd(prev_end, preint, gravity_w, use_wheel);
  return s;
}

NavState predictStateAt(const NavState& from, std::span<const ImuSample> imu, std::span<const WheelSample> wheel,
                        int64_t t_ns, const Eigen::Vector3d& gravity_w, const Eigen::Isometry3d& T_imu_wheel,
                        bool use_wheel) {
  if (t_ns <= from.t_ns) return from;
  PreintegrationConfig cfg;
  cfg.compute_covariance = false;
  const Preintegration pre(imu, use_wheel ? wheel : std::span<const WheelSample>(), from.t_ns, t_ns, from.ba,
                           from.bg, T_imu_wheel, cfg);
  return predictEnd(from, pre, gravity_w, use_wheel);
}

Eigen::Isometry3d poseOf(const NavState& x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = x.q.normalized().toRotationMatrix();
  T.translation() = x.p;
  return T;
}

Eigen::Isometry3d predictPoseAt(const NavState& from, std::span<const ImuSample> imu,
                                std::span<const WheelSample> wheel, int64_t t_ns, const Eigen::Vector3d& gravity_w,
                                const Eigen::Isometry3d& T_imu_wheel, bool use_wheel) {
  return poseOf(predictStateAt(from, imu, wheel, t_ns, gravity_w, T_imu_wheel, use_wheel));
}

ConstantVelocityPrediction predictConstantVelocity(const NavState& prev_end, const NavState& last_end,
                                                   int64_t t_begin_ns, int64_t t_end_ns) {
  const Eigen::Isometry3d T_rel = poseOf(prev_end).inverse() * poseOf(last_end);
  const double dt_prev = static_cast<double>(last_end.t_ns - prev_end.t_ns);
  const auto scaled = [&](double k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = so3::exp(k * so3::log(T_rel.linear()));
    T.translation() = k * T_rel.translation();
    return T;
  };
  const Eigen::Isometry3d T_b =
      poseOf(last_end) * scaled(static_cast<double>(t_begin_ns - last_end.t_ns) / dt_prev);
  const Eigen::Isometry3d T_be = scaled(static_cast<double>(t_end_ns - t_begin_ns) / dt_prev);
  const Eigen::Isometry3d T_e = T_b * T_be;
  ConstantVelocityPrediction out;
  out.state.begin = last_end;
  out.state.begin.t_ns = t_begin_ns;
  out.state.begin.p = T_b.translation();
  out.state.begin.q = Eigen::Quaterniond(T_b.linear()).normalized();
  out.state.end = last_end;
  out.state.end.t_ns = t_end_ns;
  out.state.end.p = T_e.translation();
  out.state.end.q = Eigen::Quaterniond(T_e.linear()).normalized();
  out.motion_p = T_be.translation();
  out.motion_q = Eigen::Quaterniond(T_be.linear()).normalized();
  return out;
}

}  // namespace liwo
