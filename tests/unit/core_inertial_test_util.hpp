#pragma once
// Test helpers for the inertial/wheel residuals: numeric central-difference Jacobians of a Ceres cost function,
// with right perturbation q Exp(d) for 4-sized (quaternion) blocks, compared with the analytic ones.
#include <ceres/cost_function.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <vector>

#include "liwo/core/so3.hpp"

namespace liwo::test {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Returns the largest |analytic - numeric| / max(1, |analytic|_max) over all blocks; also EXPECTs the fourth
// column of every quaternion block to be zero.
inline double jacobianError(const ceres::CostFunction& f, std::vector<double*> params, double h = 1e-6) {
  const int nr = f.num_residuals();
  const std::vector<int32_t>& sizes = f.parameter_block_sizes();
  std::vector<RowMatrix> J(sizes.size());
  std::vector<double*> jac_ptrs(sizes.size());
  for (size_t k = 0; k < sizes.size(); ++k) {
    J[k] = RowMatrix::Constant(nr, sizes[k], 12345.0);  // poison: every entry must be written
    jac_ptrs[k] = J[k].data();
  }
  Eigen::VectorXd r0(nr);
  EXPECT_TRUE(f.Evaluate(params.data(), r0.data(), jac_ptrs.data()));
  double worst = 0.0;
  for (size_t k = 0; k < sizes.size(); ++k) {
    const bool is_quat = sizes[k] == 4;
    const int tangent = is_quat ? 3 : sizes[k];
    const std::vector<double> saved(params[k], params[k] + sizes[k]);
    RowMatrix Jn(nr, tangent);
    for (int i = 0; i < tangent; ++i) {
      Eigen::VectorXd rp(nr), rm(nr);
      for (int sgn : {+1, -1}) {
        if (is_quat) {
          Eigen::Vector3d d = Eigen::Vector3d::Zero();
          d[i] = sgn * h;
          const Eigen::Quaterniond q0(saved[3], saved[0], saved[1], saved[2]);
          const Eigen::Quaterniond q1 = q0 * so3::expQ(d);
          params[k][0] = q1.x(), params[k][1] = q1.y(), params[k][2] = q1.z(), params[k][3] = q1.w();
        } else {
          params[k][i] = saved[i] + sgn * h;
        }
        EXPECT_TRUE(f.Evaluate(params.data(), (sgn > 0 ? rp : rm).data(), nullptr));
        std::copy(saved.begin(), saved.end(), params[k]);
      }
      Jn.col(i) = (rp - rm) / (2.0 * h);
    }
    const RowMatrix Ja = J[k].leftCols(tangent);
    if (is_quat) {
      EXPECT_EQ(J[k].col(3).cwiseAbs().maxCoeff(), 0.0) << "block " << k << " 4th column";
    }
    const double scale = std::max(1.0, Ja.cwiseAbs().maxCoeff());
    const double err = (Ja - Jn).cwiseAbs().maxCoeff() / scale;
    EXPECT_LT(err, 1e-6) << "block " << k << "\nanalytic\n" << Ja << "\nnumeric\n" << Jn;
    worst = std::max(worst, err);
  }
  return worst;
}

}  // namespace liwo::test

#include <Eigen/Geometry>

#include "liwo/core/types.hpp"

namespace liwo::test {

// A vehicle driving a circle at constant speed and yaw rate on a (tilted) plane, with an IMU mounted at a
// lever arm and rotation from the wheel frame. Everything in closed form: truth for all inertial tests.
struct CircleMotion {
  double speed_mps = 5.0;
  double yaw_rate_radps = 0.3;
  double track_m = 1.5;
  Eigen::Matrix3d R_off =
      (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()) *
       Eigen::AngleAxisd(-0.03, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  Eigen::Vector3d p0{1.0, 2.0, 0.5};
  Eigen::Vector3d g_w{0.0, 0.0, -9.81};
  Eigen::Isometry3d T_imu_wheel = [] {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() =
        (Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()))
            .toRotationMatrix();
    T.translation() = Eigen::Vector3d(-0.8, 0.1, -0.4);  // wheel (rear axle) origin in the IMU frame
    return T;
  }();

  static double sec(int64_t t_ns) { return 1e-9 * static_cast<double>(t_ns); }
  Eigen::Matrix3d R_ok() const { return T_imu_wheel.linear(); }
  Eigen::Vector3d t_ok() const { return T_imu_wheel.translation(); }
  Eigen::Matrix3d R_wk(double t) const {
    return R_off * Eigen::AngleAxisd(yaw_rate_radps * t, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  }
  Eigen::Vector3d p_k(double t) const {
    const double w = yaw_rate_radps, s = speed_mps;
    const Eigen::Vector3d c = std::abs(w) < 1e-12
                                  ? Eigen::Vector3d(s * t, 0, 0)
                                  : Eigen::Vector3d(s / w * std::sin(w * t), s / w * (1 - std::cos(w * t)), 0);
    return p0 + R_off * c;
  }
  Eigen::Vector3d v_k(double t) const {
    const double w = yaw_rate_radps;
    return R_off * (speed_mps * Eigen::Vector3d(std::cos(w * t), std::sin(w * t), 0));
  }
  Eigen::Vector3d a_k(double t) const {
    const double w = yaw_rate_radps;
    return R_off * (speed_mps * w * Eigen::Vector3d(-std::sin(w * t), std::cos(w * t), 0));
  }
  Eigen::Vector3d omega_imu() const { return R_ok() * Eigen::Vector3d(0, 0, yaw_rate_radps); }
  Eigen::Matrix3d R_wi(double t) const { return R_wk(t) * R_ok().transpose(); }

  NavState state(int64_t t_ns, const Eigen::Vector3d& ba = Eigen::Vector3d::Zero(),
                 const Eigen::Vector3d& bg = Eigen::Vector3d::Zero()) const {
    const double t = sec(t_ns);
    const Eigen::Matrix3d R = R_wi(t);
    const Eigen::Matrix3d W = so3::hat(omega_imu());
    NavState x;
    x.t_ns = t_ns;
    x.q = Eigen::Quaterniond(R).normalized();
    x.p = p_k(t) - R * t_ok();
    x.v = v_k(t) - R * W * t_ok();
    x.ba = ba;
    x.bg = bg;
    return x;
  }
  ImuSample imu(int64_t t_ns, const Eigen::Vector3d& ba = Eigen::Vector3d::Zero(),
                const Eigen::Vector3d& bg = Eigen::Vector3d::Zero()) const {
    const double t = sec(t_ns);
    const Eigen::Matrix3d R = R_wi(t);
    const Eigen::Matrix3d W = so3::hat(omega_imu());
    const Eigen::Vector3d a_i = a_k(t) - R * W * W * t_ok();
    ImuSample s;
    s.t_ns = t_ns;
    s.gyro_radps = omega_imu() + bg;
    s.acc_mps2 = R.transpose() * (a_i - g_w) + ba;
    return s;
  }
  WheelSample wheel(int64_t t_ns) const {
    WheelSample w;
    w.t_ns = t_ns;
    w.left_mps = speed_mps - 0.5 * yaw_rate_radps * track_m;
    w.right_mps = speed_mps + 0.5 * yaw_rate_radps * track_m;
    return w;
  }
  std::vector<ImuSample> imuSeries(int64_t t0_ns, int64_t t1_ns, int64_t step_ns,
                                   const Eigen::Vector3d& ba = Eigen::Vector3d::Zero(),
                                   const Eigen::Vector3d& bg = Eigen::Vector3d::Zero()) const {
    std::vector<ImuSample> out;
    for (int64_t t = t0_ns; t <= t1_ns; t += step_ns) out.push_back(imu(t, ba, bg));
    return out;
  }
  std::vector<WheelSample> wheelSeries(int64_t t0_ns, int64_t t1_ns, int64_t step_ns) const {
    std::vector<WheelSample> out;
    for (int64_t t = t0_ns; t <= t1_ns; t += step_ns) out.push_back(wheel(t));
    return out;
  }
};

}  // namespace liwo::test
