#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "core_inertial_test_util.hpp"
#include "liwo/core/inertial_terms.hpp"

namespace liwo {
namespace {

constexpr int64_t kMs = 1'000'000;

struct Sweep {
  test::CircleMotion m;
  Eigen::Vector3d ba{0.06, -0.04, 0.05}, bg{0.003, -0.002, 0.004};
  int64_t t0 = 500 * kMs, t1 = 600 * kMs;
  std::vector<ImuSample> imu = m.imuSeries(0, 1000 * kMs, 5 * kMs, ba, bg);
  std::vector<WheelSample> wheel = m.wheelSeries(2 * kMs, 1000 * kMs, 10 * kMs);
  InertialTermsConfig cfg = [this] {
    InertialTermsConfig c;
    c.gravity_w = m.g_w;
    // c.T_imu_wheel left at identity on purpose: with a preintegration its extrinsic must be used.
    c.track_width_m = m.track_m;
    return c;
  }();
};

struct Errors {
  double p, q, v;
};
Errors errorsOf(const StateBlocks& b, const NavState& truth) {
  const NavState x = b.toState();
  return {(x.p - truth.p).norm(), so3::logQ(truth.q.conjugate() * x.q).norm(), (x.v - truth.v).norm()};
}

// Perturbs the end state like a bad prediction would (30 cm, 3 deg, 0.5 m/s) and solves.
ceres::Solver::Summary solvePerturbed(Sweep& s, Mode mode, bool with_wheel, StateBlocks& b, StateBlocks& e,
                                      InertialTermsReport& rep,
                                      const Eigen::Vector3d& prev_v_error = Eigen::Vector3d::Zero()) {
  const NavState truth_b = s.m.state(s.t0, s.ba, s.bg);
  NavState prev_end = truth_b;
  prev_end.v += prev_v_error;
  NavState guess_e = s.m.state(s.t1, s.ba, s.bg);
  guess_e.p += Eigen::Vector3d(0.3, -0.2, 0.1);
  guess_e.q = guess_e.q * so3::expQ(Eigen::Vector3d(0.02, -0.03, 0.05));
  guess_e.v += Eigen::Vector3d(0.5, -0.3, 0.2);
  NavState guess_b = truth_b;
  guess_b.p += Eigen::Vector3d(0.05, 0.05, -0.05);
  b = StateBlocks::fromState(guess_b);
  e = StateBlocks::fromState(guess_e);
  const std::span<const WheelSample> wheel =
      with_wheel ? std::span<const WheelSample>(s.wheel) : std::span<const WheelSample>();
  Preintegration pre(s.imu, wheel, s.t0, s.t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), s.m.T_imu_wheel);
  ceres::Problem problem;
  rep = addInertialWheelResiduals(problem, b, e, prev_end, &pre, wheelAt(wheel, s.t0), wheelAt(wheel, s.t1), mode,
                                  s.cfg);
  ceres::Solver::Options opt;
  opt.max_num_iterations = 30;
  opt.function_tolerance = 1e-12;
  opt.gradient_tolerance = 1e-14;
  opt.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  return summary;
}

TEST(InertialTerms, LiwoConvergesToTruthFromPerturbedStart) {
  Sweep s;
  s.cfg.use_yaw_rate = true;  // off by default (inertial_terms.hpp), still a term that must be right
  StateBlocks b, e;
  InertialTermsReport rep;
  const ceres::Solver::Summary sum = solvePerturbed(s, Mode::kLiwo, true, b, e, rep);
  EXPECT_TRUE(sum.IsSolutionUsable()) << sum.BriefReport();
  EXPECT_TRUE(rep.consistency && rep.imu && rep.eta && rep.wheel_begin && rep.wheel_end);
  EXPECT_TRUE(rep.yaw_rate_begin && rep.yaw_rate_end);
  EXPECT_EQ(rep.residual_blocks, 6);
  EXPECT_TRUE(rep.skipped.empty()) << rep.skipped;
  const Errors eb = errorsOf(b, s.m.state(s.t0)), ee = errorsOf(e, s.m.state(s.t1));
  EXPECT_LT(eb.p, 2e-3);
  EXPECT_LT(ee.p, 5e-3);
  EXPECT_LT(ee.q, 1e-3);
  EXPECT_LT(ee.v, 1e-2);
  EXPECT_LT((e.toState().bg - s.bg).norm(), 1e-3);
}

TEST(InertialTerms, LioWithoutWheelsConverges) {
  Sweep s;
  StateBlocks b, e;
  InertialTermsReport rep;
  const ceres::Solver::Summary sum = solvePerturbed(s, Mode::kLio, false, b, e, rep);
  EXPECT_TRUE(sum.IsSolutionUsable()) << sum.BriefReport();
  EXPECT_TRUE(rep.imu);
  EXPECT_FALSE(rep.eta || rep.wheel_begin || rep.wheel_end || rep.yaw_rate_begin);
  EXPECT_EQ(rep.residual_blocks, 2);
  const Errors ee = errorsOf(e, s.m.state(s.t1));
  EXPECT_LT(ee.p, 1e-2);
  EXPECT_LT(ee.q, 2e-3);
  EXPECT_LT(ee.v, 5e-2);
}

TEST(InertialTerms, LiwoModeWithoutWheelDataDegradesToLio) {
  Sweep s;
  StateBlocks b, e;
  InertialTermsReport rep;
  const ceres::Solver::Summary sum = solvePerturbed(s, Mode::kLiwo, false, b, e, rep);
  EXPECT_TRUE(sum.IsSolutionUsable());
  EXPECT_TRUE(rep.imu);
  EXPECT_FALSE(rep.eta || rep.wheel_begin || rep.wheel_end);
  EXPECT_NE(rep.skipped.find("eta"), std::string::npos) << rep.skipped;
  EXPECT_LT(errorsOf(e, s.m.state(s.t1)).p, 1e-2);
}

TEST(InertialTerms, WheelsCorrectAWrongVelocityPriorThatImuAloneCannot) {
  Sweep s;
  s.cfg.consistency_covariance = consistencyCovariance(0.01, 0.002, 0.5, 0.02, 0.002);  // weak velocity prior
  const Eigen::Vector3d prior_error(0.4, -0.3, 0.0);
  StateBlocks b1, e1, b2, e2;
  InertialTermsReport rep;
  solvePerturbed(s, Mode::kLio, false, b1, e1, rep, prior_error);
  solvePerturbed(s, Mode::kLiwo, true, b2, e2, rep, prior_error);
  const double lio = errorsOf(b1, s.m.state(s.t0)).v, liwo = errorsOf(b2, s.m.state(s.t0)).v;
  EXPECT_GT(lio, 0.3);  // nothing but the prior observes the velocity
  EXPECT_LT(liwo, 0.05) << "lio " << lio;
}

TEST(InertialTerms, LidarModeAddsOnlyConsistencyAndSetsManifolds) {
  Sweep s;
  StateBlocks b = StateBlocks::fromState(s.m.state(s.t0)), e = StateBlocks::fromState(s.m.state(s.t1));
  Preintegration pre(s.imu, s.wheel, s.t0, s.t1, s.ba, s.bg, s.m.T_imu_wheel);
  ceres::Problem problem;
  const InertialTermsReport rep = addInertialWheelResiduals(
      problem, b, e, s.m.state(s.t0), &pre, wheelAt(s.wheel, s.t0), wheelAt(s.wheel, s.t1), Mode::kLidar, s.cfg);
  EXPECT_TRUE(rep.consistency);
  EXPECT_FALSE(rep.imu || rep.wheel_begin);
  EXPECT_EQ(problem.NumResidualBlocks(), 1);
  ASSERT_TRUE(problem.HasParameterBlock(e.q));
  EXPECT_NE(problem.GetManifold(b.q), nullptr);
  EXPECT_NE(problem.GetManifold(e.q), nullptr);
  EXPECT_EQ(problem.ParameterBlockTangentSize(e.q), 3);
}

TEST(InertialTerms, NoImuInLiwoStillAddsWheelVelocity) {
  Sweep s;
  StateBlocks b = StateBlocks::fromState(s.m.state(s.t0)), e = StateBlocks::fromState(s.m.state(s.t1));
  s.cfg.T_imu_wheel = s.m.T_imu_wheel;
  ceres::Problem problem;
  const InertialTermsReport rep = addInertialWheelResiduals(
      problem, b, e, s.m.state(s.t0), nullptr, wheelAt(s.wheel, s.t0), wheelAt(s.wheel, s.t1), Mode::kLiwo, s.cfg);
  EXPECT_FALSE(rep.imu);
  EXPECT_TRUE(rep.wheel_begin && rep.wheel_end);
  EXPECT_FALSE(rep.yaw_rate_begin);
  EXPECT_NE(rep.skipped.find("imu"), std::string::npos);
}

TEST(InertialTerms, RepropagatesWhenBeginBiasMovedFar) {
  Sweep s;
  NavState xb = s.m.state(s.t0, s.ba, s.bg);
  StateBlocks b = StateBlocks::fromState(xb), e = StateBlocks::fromState(s.m.state(s.t1, s.ba, s.bg));
  Preintegration pre(s.imu, s.wheel, s.t0, s.t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                     s.m.T_imu_wheel);
  s.cfg.repropagate_ba_threshold = 0.05;  // |ba| = 0.088 > 0.05
  ceres::Problem problem;
  const InertialTermsReport rep =
      addInertialWheelResiduals(problem, b, e, xb, &pre, std::nullopt, std::nullopt, Mode::kLio, s.cfg);
  EXPECT_TRUE(rep.repropagated);
  EXPECT_TRUE(pre.delta().ba_lin.isApprox(s.ba));
}

TEST(WheelAt, InterpolatesAndRefusesHoles) {
  const std::vector<WheelSample> w = {{0, 1.0, 2.0}, {10 * kMs, 2.0, 4.0}, {500 * kMs, 0.0, 0.0}};
  const auto mid = wheelAt(w, 5 * kMs);
  ASSERT_TRUE(mid.has_value());
  EXPECT_DOUBLE_EQ(mid->left_mps, 1.5);
  EXPECT_DOUBLE_EQ(mid->right_mps, 3.0);
  EXPECT_FALSE(wheelAt(w, 250 * kMs).has_value());  // inside a 490 ms hole
  EXPECT_TRUE(wheelAt(w, 550 * kMs).has_value());   // held 50 ms past the end
  EXPECT_FALSE(wheelAt(w, 700 * kMs).has_value());
  EXPECT_FALSE(wheelAt({}, 0).has_value());
}

}  // namespace
}  // namespace liwo
