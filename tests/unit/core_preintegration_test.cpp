#include <gtest/gtest.h>

#include <random>

#include "core_inertial_test_util.hpp"
#include "liwo/core/preintegration.hpp"

namespace liwo {
namespace {

constexpr int64_t kMs = 1'000'000;

struct Truth {
  Eigen::Vector3d alpha, beta, eta;
  Eigen::Quaterniond gamma;
};

// The increments implied by two true states (the definitions the residual of eq. 11 uses).
Truth truthBetween(const NavState& b, const NavState& e, const Eigen::Vector3d& g, const Eigen::Vector3d& t_ok) {
  const double T = 1e-9 * static_cast<double>(e.t_ns - b.t_ns);
  const Eigen::Matrix3d RbT = b.q.toRotationMatrix().transpose();
  Truth t;
  t.alpha = RbT * (e.p - b.p - b.v * T - 0.5 * g * T * T);
  t.beta = RbT * (e.v - b.v - g * T);
  t.gamma = b.q.conjugate() * e.q;
  t.eta = RbT * (e.p - b.p) - t_ok + RbT * e.q.toRotationMatrix() * t_ok;
  return t;
}

TEST(Preintegration, ConstantAccelerationAndTurnRateIsExact) {
  // R(t) = Exp(w t), world acceleration constant: R(t) f(t) = a_w - g is constant, so midpoint is exact.
  const Eigen::Vector3d w(0.2, -0.1, 0.5), a_w(1.0, -0.5, 0.3), g(0, 0, -9.81);
  const Eigen::Vector3d ba(0.05, -0.03, 0.02), bg(0.01, 0.02, -0.015);
  const double s = 3.0;  // wheel speed, wheel frame = IMU frame rotated by R_ok, no lever arm needed for eta
  Eigen::Isometry3d T_ok = Eigen::Isometry3d::Identity();
  T_ok.linear() = so3::exp(Eigen::Vector3d(0, 0, 0.2));
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  for (int64_t t = 0; t <= 600 * kMs; t += 5 * kMs) {
    const double ts = 1e-9 * static_cast<double>(t);
    imu.push_back({t, w + bg, so3::exp(w * ts).transpose() * (a_w - g) + ba});
    wheel.push_back({t, s, s});
  }
  const int64_t t0 = 100 * kMs, t1 = 500 * kMs;
  const Preintegration pre(imu, wheel, t0, t1, ba, bg, T_ok);
  const PreintegratedDelta& d = pre.delta();
  ASSERT_TRUE(pre.stats().valid);
  EXPECT_TRUE(pre.stats().has_wheel);
  EXPECT_EQ(pre.stats().imu_steps, 80);
  EXPECT_EQ(pre.stats().imu_gaps, 0);
  const double T = 0.4;
  const Eigen::Matrix3d R0 = so3::exp(w * 0.1);  // o_b frame is the IMU at t0
  EXPECT_NEAR(d.dt_s, T, 1e-12);
  EXPECT_LT((d.alpha - 0.5 * R0.transpose() * (a_w - g) * T * T).norm(), 1e-10);
  EXPECT_LT((d.beta - R0.transpose() * (a_w - g) * T).norm(), 1e-10);
  EXPECT_LT(so3::logQ(d.gamma.conjugate() * so3::expQ(w * T)).norm(), 1e-12);
  // eta = int_0^T Exp(w t) dt R_ok [s,0,0] = T Jr(wT)^T R_ok [s,0,0]; trapezoid error O((|w| dt)^2).
  const Eigen::Vector3d eta_true =
      T * so3::rightJacobian(w * T).transpose() * T_ok.linear() * Eigen::Vector3d(s, 0, 0);
  EXPECT_LT((d.eta - eta_true).norm(), 1e-6 * eta_true.norm());
}

TEST(Preintegration, CircleWithLeverArmMatchesClosedForm) {
  const test::CircleMotion m;
  const Eigen::Vector3d ba(0.1, -0.05, 0.08), bg(0.003, -0.002, 0.004);
  // 400 Hz IMU, 100 Hz wheel on an offset clock, window ends between samples.
  const auto imu = m.imuSeries(0, 1200 * kMs, 2'500'000, ba, bg);
  const auto wheel = m.wheelSeries(3 * kMs, 1200 * kMs, 10 * kMs);
  const int64_t t0 = 101'234'567, t1 = 1'050'765'432;
  const Preintegration pre(imu, wheel, t0, t1, ba, bg, m.T_imu_wheel);
  ASSERT_TRUE(pre.stats().valid);
  ASSERT_TRUE(pre.stats().has_wheel);
  EXPECT_FALSE(pre.stats().imu_extrapolated);
  const Truth tr = truthBetween(m.state(t0), m.state(t1), m.g_w, m.t_ok());
  const PreintegratedDelta& d = pre.delta();
  EXPECT_LT((d.alpha - tr.alpha).norm(), 2e-5) << d.alpha.transpose() << " vs " << tr.alpha.transpose();
  EXPECT_LT((d.beta - tr.beta).norm(), 2e-5);
  EXPECT_LT(so3::logQ(tr.gamma.conjugate() * d.gamma).norm(), 1e-9);
  EXPECT_LT((d.eta - tr.eta).norm(), 2e-5) << d.eta.transpose() << " vs " << tr.eta.transpose();
  EXPECT_GT(tr.eta.norm(), 4.0);  // the test moves: ~4.7 m
}

TEST(Preintegration, BiasJacobiansMatchReintegration) {
  const test::CircleMotion m;
  const auto imu = m.imuSeries(0, 600 * kMs, 5 * kMs);
  const auto wheel = m.wheelSeries(0, 600 * kMs, 10 * kMs);
  const Eigen::Vector3d ba0(0.02, 0.01, -0.03), bg0(0.001, -0.002, 0.001);
  const Preintegration pre(imu, wheel, 50 * kMs, 550 * kMs, ba0, bg0, m.T_imu_wheel);
  const PreintegratedDelta& d = pre.delta();
  const double h = 1e-5;
  auto at = [&](const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) {
    return Preintegration(imu, wheel, 50 * kMs, 550 * kMs, ba, bg, m.T_imu_wheel).delta();
  };
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d e = Eigen::Vector3d::Unit(i) * h;
    const PreintegratedDelta pa = at(ba0 + e, bg0), ma = at(ba0 - e, bg0);
    const PreintegratedDelta pg = at(ba0, bg0 + e), mg = at(ba0, bg0 - e);
    const auto check = [](const Eigen::Vector3d& num, const Eigen::Vector3d& ana, const char* what) {
      EXPECT_LT((num - ana).norm(), 1e-6 * std::max(1.0, ana.norm())) << what << "\n"
                                                                      << num.transpose() << "\n"
                                                                      << ana.transpose();
    };
    check((pa.alpha - ma.alpha) / (2 * h), d.J_alpha_ba.col(i), "J_alpha_ba");
    check((pg.alpha - mg.alpha) / (2 * h), d.J_alpha_bg.col(i), "J_alpha_bg");
    check((pa.beta - ma.beta) / (2 * h), d.J_beta_ba.col(i), "J_beta_ba");
    check((pg.beta - mg.beta) / (2 * h), d.J_beta_bg.col(i), "J_beta_bg");
    check(so3::logQ(mg.gamma.conjugate() * pg.gamma) / (2 * h), d.J_gamma_bg.col(i), "J_gamma_bg");
    check((pg.eta - mg.eta) / (2 * h), d.J_eta_bg.col(i), "J_eta_bg");
    EXPECT_LT((pa.eta - ma.eta).norm(), 1e-15) << "eta must not depend on ba";
  }
  // First-order correction for a realistic bias change is far better than none.
  const Eigen::Vector3d dba(0.05, -0.04, 0.03), dbg(0.004, 0.003, -0.005);
  const PreintegratedDelta re = at(ba0 + dba, bg0 + dbg);
  EXPECT_LT((d.correctedAlpha(ba0 + dba, bg0 + dbg) - re.alpha).norm(), 0.05 * (d.alpha - re.alpha).norm());
  EXPECT_LT((d.correctedBeta(ba0 + dba, bg0 + dbg) - re.beta).norm(), 0.05 * (d.beta - re.beta).norm());
  EXPECT_LT(so3::logQ(d.correctedGamma(bg0 + dbg).conjugate() * re.gamma).norm(),
            0.05 * so3::logQ(d.gamma.conjugate() * re.gamma).norm());
  EXPECT_LT((d.correctedEta(bg0 + dbg) - re.eta).norm(), 0.05 * (d.eta - re.eta).norm());
}

TEST(Preintegration, CovarianceMatchesMonteCarlo) {
  test::CircleMotion m;
  m.speed_mps = 3.0;
  PreintegrationConfig cfg;
  cfg.noise.acc_noise_density = 0.05;
  cfg.noise.gyro_noise_density = 0.004;
  cfg.noise.acc_bias_rw = 0.02;
  cfg.noise.gyro_bias_rw = 0.002;
  cfg.noise.wheel_speed_noise_density = 0.05;
  cfg.noise.wheel_lateral_noise_density = 0.0;  // a WheelSample has no lateral channel to simulate
  const int64_t step = 5 * kMs, t0 = 0, t1 = 500 * kMs;
  const double dt = 1e-9 * static_cast<double>(step);
  const auto imu = m.imuSeries(t0, t1, step);
  const auto wheel = m.wheelSeries(t0, t1, step);
  const Preintegration ref(imu, wheel, t0, t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), m.T_imu_wheel,
                           cfg);
  const Matrix18d P = ref.delta().covariance;

  PreintegrationConfig mc_cfg = cfg;
  mc_cfg.compute_covariance = false;
  std::mt19937 rng(7);
  std::normal_distribution<double> N01;
  auto randn3 = [&] { return Eigen::Vector3d(N01(rng), N01(rng), N01(rng)); };
  const int runs = 2000;
  Matrix18d C = Matrix18d::Zero();
  double nees = 0.0;
  const Matrix18d P_inv = P.inverse();
  for (int r = 0; r < runs; ++r) {
    std::vector<ImuSample> ni = imu;
    std::vector<WheelSample> nw = wheel;
    Eigen::Vector3d ba = Eigen::Vector3d::Zero(), bg = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < ni.size(); ++k) {
      if (k > 0) {
        ba += cfg.noise.acc_bias_rw * std::sqrt(dt) * randn3();
        bg += cfg.noise.gyro_bias_rw * std::sqrt(dt) * randn3();
      }
      ni[k].acc_mps2 += ba + cfg.noise.acc_noise_density / std::sqrt(dt) * randn3();
      ni[k].gyro_radps += bg + cfg.noise.gyro_noise_density / std::sqrt(dt) * randn3();
      const double dv = cfg.noise.wheel_speed_noise_density / std::sqrt(dt) * N01(rng);
      nw[k].left_mps += dv;
      nw[k].right_mps += dv;
    }
    const PreintegratedDelta d =
        Preintegration(ni, nw, t0, t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), m.T_imu_wheel, mc_cfg)
            .delta();
    Eigen::Matrix<double, 18, 1> e;
    // Error = truth minus estimate (the convention of the error state: truth = estimate + J * bias error).
    e << ref.delta().alpha - d.alpha, ref.delta().beta - d.beta,
        so3::logQ(d.gamma.conjugate() * ref.delta().gamma), ref.delta().eta - d.eta, ba, bg;
    C += e * e.transpose() / runs;
    nees += e.dot(P_inv * e) / runs;
  }
  for (int i = 0; i < 18; ++i) {
    EXPECT_GT(C(i, i), 0.8 * P(i, i)) << "row " << i;
    EXPECT_LT(C(i, i), 1.25 * P(i, i)) << "row " << i;
  }
  // Correlations that matter (alpha-beta, alpha-theta, eta-theta) agree too.
  for (int i = 0; i < 18; ++i) {
    for (int j = 0; j < i; ++j) {
      const double rho_p = P(i, j) / std::sqrt(P(i, i) * P(j, j));
      const double rho_c = C(i, j) / std::sqrt(C(i, i) * C(j, j));
      EXPECT_NEAR(rho_c, rho_p, 0.1) << i << "," << j;
    }
  }
  EXPECT_NEAR(nees, 18.0, 18.0 * 0.15);
}

TEST(Preintegration, RejectsNonMonotonicAndNonFiniteAndCountsGaps) {
  const test::CircleMotion m;
  auto imu = m.imuSeries(0, 500 * kMs, 5 * kMs);
  const Preintegration clean(imu, {}, 20 * kMs, 480 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                             m.T_imu_wheel);
  std::vector<ImuSample> bad = imu;
  bad.insert(bad.begin() + 30, bad[29]);           // duplicate time
  bad.insert(bad.begin() + 50, m.imu(100 * kMs));  // back in time
  ImuSample nan = m.imu(301 * kMs);
  nan.acc_mps2.x() = std::numeric_limits<double>::quiet_NaN();
  bad.insert(bad.begin() + 63, nan);
  const Preintegration p(bad, {}, 20 * kMs, 480 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                         m.T_imu_wheel);
  EXPECT_EQ(p.stats().rejected_non_monotonic, 3);
  EXPECT_FALSE(p.stats().has_wheel);
  EXPECT_TRUE(p.delta().alpha.isApprox(clean.delta().alpha, 1e-12));
  EXPECT_TRUE(p.delta().alpha.allFinite());
  EXPECT_TRUE(p.delta().covariance.allFinite());

  std::vector<ImuSample> gappy;
  for (const ImuSample& s : imu) {
    if (s.t_ns < 200 * kMs || s.t_ns > 300 * kMs) gappy.push_back(s);
  }
  const Preintegration g(gappy, {}, 20 * kMs, 480 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                         m.T_imu_wheel);
  EXPECT_EQ(g.stats().imu_gaps, 1);
  EXPECT_EQ(g.stats().longest_step_ns, 110 * kMs);
  EXPECT_EQ(clean.stats().imu_gaps, 0);
}

TEST(Preintegration, WithoutWheelCoverageEtaIsOmitted) {
  const test::CircleMotion m;
  const auto imu = m.imuSeries(0, 500 * kMs, 5 * kMs);
  const auto wheel_half = m.wheelSeries(0, 200 * kMs, 10 * kMs);
  const Preintegration p(imu, wheel_half, 20 * kMs, 480 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                         m.T_imu_wheel);
  EXPECT_TRUE(p.stats().valid);
  EXPECT_FALSE(p.stats().has_wheel);
  EXPECT_FALSE(p.delta().has_eta);
  EXPECT_EQ(p.delta().eta.norm(), 0.0);
  // IMU part identical to a run without any wheel data.
  const Preintegration q(imu, {}, 20 * kMs, 480 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                         m.T_imu_wheel);
  EXPECT_TRUE(p.delta().beta.isApprox(q.delta().beta, 1e-14));
}

TEST(Preintegration, NoImuIsInvalidAndEmptyWindowIsIdentity) {
  const test::CircleMotion m;
  const Preintegration none({}, {}, 0, 100 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), m.T_imu_wheel);
  EXPECT_FALSE(none.stats().valid);
  const auto imu = m.imuSeries(0, 500 * kMs, 5 * kMs);
  const Preintegration zero(imu, {}, 100 * kMs, 100 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                            m.T_imu_wheel);
  EXPECT_TRUE(zero.stats().valid);
  EXPECT_EQ(zero.stats().imu_steps, 0);
  EXPECT_EQ(zero.delta().alpha.norm(), 0.0);
  EXPECT_TRUE(zero.delta().gamma.isApprox(Eigen::Quaterniond::Identity()));
}

TEST(Preintegration, RepropagatesOnlyBeyondThreshold) {
  const test::CircleMotion m;
  const auto imu = m.imuSeries(0, 500 * kMs, 5 * kMs);
  const auto wheel = m.wheelSeries(0, 500 * kMs, 10 * kMs);
  Preintegration p(imu, wheel, 20 * kMs, 480 * kMs, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                   m.T_imu_wheel);
  EXPECT_FALSE(p.repropagateIfNeeded(Eigen::Vector3d(0.01, 0, 0), Eigen::Vector3d::Zero(), 0.1, 0.01));
  EXPECT_EQ(p.delta().ba_lin.norm(), 0.0);
  const Eigen::Vector3d ba(0.2, 0, 0), bg(0, 0, 0.02);
  EXPECT_TRUE(p.repropagateIfNeeded(ba, bg, 0.1, 0.01));
  const Preintegration fresh(imu, wheel, 20 * kMs, 480 * kMs, ba, bg, m.T_imu_wheel);
  EXPECT_TRUE(p.delta().alpha.isApprox(fresh.delta().alpha, 1e-14));
  EXPECT_TRUE(p.delta().eta.isApprox(fresh.delta().eta, 1e-14));
  EXPECT_TRUE(p.delta().ba_lin.isApprox(ba));
}

}  // namespace
}  // namespace liwo
