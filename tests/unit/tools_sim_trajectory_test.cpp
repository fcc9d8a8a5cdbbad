// The simulated motion is smooth and self-consistent: integrating the simulator's own IMU (noise off) from the
// true initial state reproduces its ground truth.
#include <gtest/gtest.h>

#include <cmath>

#include "liwo/core/so3.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_imu.hpp"
#include "liwo/tools/sim_trajectory.hpp"

namespace liwo::sim {
namespace {

const Eigen::Vector3d kGravity(0, 0, -9.80665);

// Second-order strapdown integration of exact IMU samples: rotation by the mean rate, velocity and position by
// the trapezoid of the world accelerations at both ends of each step.
double integrationError(const SimConfig& cfg, double t0, double t1, double rate_hz, double* rot_err = nullptr) {
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, t1 + 1.0);
  ImuSimConfig ic = cfg.imu;
  ic.noise = false;
  ic.rate_hz = rate_hz;
  ImuSimulator imu(ic, kGravity, 1);
  const double dt = 1.0 / rate_hz;
  TrajectorySample s = traj.sample(t0);
  Eigen::Matrix3d R = s.R;
  Eigen::Vector3d p = s.p, v = s.v;
  ImuSample m = imu.measure(s, 0);
  const int n = static_cast<int>(std::llround((t1 - t0) * rate_hz));
  for (int k = 1; k <= n; ++k) {
    const TrajectorySample s1 = traj.sample(t0 + k * dt);
    const ImuSample m1 = imu.measure(s1, 0);
    const Eigen::Vector3d a0 = R * m.acc_mps2 + kGravity;
    const Eigen::Matrix3d R1 = R * so3::exp(0.5 * (m.gyro_radps + m1.gyro_radps) * dt);
    const Eigen::Vector3d a1 = R1 * m1.acc_mps2 + kGravity;
    p += v * dt + (a0 / 3.0 + a1 / 6.0) * dt * dt;
    v += 0.5 * (a0 + a1) * dt;
    R = R1;
    m = m1;
    s = s1;
  }
  if (rot_err) *rot_err = so3::log(s.R.transpose() * R).norm();
  return (p - s.p).norm();
}

TEST(SimTrajectory, ImuIntegratesBackToGroundTruth) {
  for (const std::string name : {"urban_loop", "hills", "parking_lot"}) {
    const SimConfig cfg = loadScene(name);
    // 10 s windows covering the start from standstill, turns and (for hills) slopes.
    for (const double t0 : {0.0, 20.0, 35.0}) {
      double rot = 0;
      const double err = integrationError(cfg, t0, t0 + 10.0, 200.0, &rot);
      EXPECT_LT(err, 0.01) << name << " from " << t0;
      EXPECT_LT(rot, 1e-4) << name << " from " << t0;
    }
  }
}

TEST(SimTrajectory, StartsAtStandstillAndIsSmooth) {
  const SimConfig cfg = loadScene("urban_loop");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 120.0);
  const TrajectorySample s0 = traj.sample(0.0);
  for (double t = 0; t < 3.9; t += 0.1) {
    const TrajectorySample s = traj.sample(t);
    EXPECT_LT(s.v.norm(), 1e-12) << t;
    EXPECT_LT(s.omega_body.norm(), 1e-9) << t;
    EXPECT_LT((s.p - s0.p).norm(), 1e-12) << t;
  }
  // Velocity is the derivative of position and acceleration the derivative of velocity, everywhere.
  const double h = 1e-4;
  double max_jump = 0.0;
  Eigen::Vector3d a_prev = traj.sample(0).a;
  for (double t = 0.01; t < 120.0; t += 0.01) {
    const TrajectorySample s = traj.sample(t), sm = traj.sample(t - h), sp = traj.sample(t + h);
    ASSERT_LT(((sp.p - sm.p) / (2 * h) - s.v).norm(), 1e-5) << t;
    ASSERT_LT(((sp.v - sm.v) / (2 * h) - s.a).norm(), 1e-4) << t;
    max_jump = std::max(max_jump, (s.a - a_prev).norm());
    a_prev = s.a;
  }
  EXPECT_LT(max_jump, 0.1);  // no step in the acceleration: at most jerk x 10 ms
  EXPECT_LT(traj.maxHorizontalAcc(), 4.0);
  EXPECT_GT(traj.maxHorizontalAcc(), 1.0);
}

TEST(SimTrajectory, ClosedLoopComesBack) {
  // A square of four 90-degree turns with equal sides is closed: after one lap the pose is the start pose.
  TrajectorySpec spec;
  spec.loop = true;
  for (int i = 0; i < 4; ++i) {
    spec.path.push_back({50.0, 0.0});
    spec.path.push_back({30.0, M_PI / 2});
  }
  spec.phases = {{0.0, 2.0}, {10.0, 1000.0}};
  const Ground flat;
  const Trajectory traj(spec, flat, 200.0);
  // Find the time of one lap length (320 m) by bisection on the path coordinate.
  double lo = 0, hi = 200;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (traj.sample(mid).path_s_m < 320.0 ? lo : hi) = mid;
  }
  const TrajectorySample s = traj.sample(lo);
  EXPECT_LT(s.p.head<2>().norm(), 1e-6);
  EXPECT_LT(so3::log(s.R).norm(), 1e-9);
  // Halfway through the second lap equals halfway through the first.
  double lo2 = 0, hi2 = 200;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo2 + hi2);
    (traj.sample(mid).path_s_m < 160.0 ? lo2 : hi2) = mid;
  }
  double lo3 = 0, hi3 = 200;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo3 + hi3);
    (traj.sample(mid).path_s_m < 480.0 ? lo3 : hi3) = mid;
  }
  EXPECT_LT((traj.sample(lo2).p - traj.sample(lo3).p).norm(), 1e-6);
}

TEST(SimTrajectory, FollowsTheTerrain) {
  const SimConfig cfg = loadScene("hills");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 100.0);
  double max_pitch = 0;
  for (double t = 0; t < 100; t += 0.5) {
    const TrajectorySample s = traj.sample(t);
    EXPECT_NEAR(s.p.z(), cfg.geometry.ground.height(s.p.x(), s.p.y()) + cfg.trajectory.imu_height_m, 1e-9);
    const Eigen::Vector2d g = cfg.geometry.ground.gradient(s.p.x(), s.p.y());
    const Eigen::Vector3d n = Eigen::Vector3d(-g.x(), -g.y(), 1).normalized();
    EXPECT_LT((s.R.col(2) - n).norm(), 1e-9);  // body z = ground normal
    max_pitch = std::max(max_pitch, std::abs(std::asin(s.R(2, 0))));
  }
  EXPECT_GT(max_pitch, 0.03);  // the drive does climb
}

TEST(SimImu, NoiseMatchesTheDensities) {
  const SimConfig cfg = loadScene("urban_loop");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 10.0);
  ImuSimConfig ic = cfg.imu;
  ic.gyro_bias_random_walk = ic.acc_bias_random_walk = 0;
  ImuSimulator noisy(ic, kGravity, 3);
  ic.noise = false;
  ImuSimulator exact(ic, kGravity, 3);
  double sg = 0, sa = 0;
  const int n = 1000;  // during the standstill
  for (int k = 0; k < n; ++k) {
    const TrajectorySample s = traj.sample(k * 0.003);
    const ImuSample a = noisy.measure(s, 0), b = exact.measure(s, 0);
    sg += (a.gyro_radps - b.gyro_radps).squaredNorm();
    sa += (a.acc_mps2 - b.acc_mps2).squaredNorm();
  }
  const double sigma_g = std::sqrt(sg / (3 * n)), sigma_a = std::sqrt(sa / (3 * n));
  EXPECT_NEAR(sigma_g, ic.gyro_noise_density * std::sqrt(ic.rate_hz), 0.1 * sigma_g);
  EXPECT_NEAR(sigma_a, ic.acc_noise_density * std::sqrt(ic.rate_hz), 0.1 * sigma_a);
  // Exact samples at standstill: gravity only, pointing up in the body.
  const ImuSample s = exact.measure(traj.sample(1.0), 0);
  EXPECT_NEAR(s.acc_mps2.norm(), 9.80665, 1e-9);
  EXPECT_GT(s.acc_mps2.z(), 9.7);
}

}  // namespace
}  // namespace liwo::sim
