// The hand-written LM backend (lm_solver.hpp) against Ceres, the reference: the same cost, gradient and
// Gauss-Newton information with Huber losses active (Ceres' corrector), the same optimum on a lio / liwo sweep
// problem with LiDAR planes, the same end-pose covariance, the time budget, and on a simulated drive in every
// mode an ATE no worse than Ceres'.
#include <ceres/ceres.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "core_inertial_test_util.hpp"
#include "liwo/core/estimator.hpp"
#include "liwo/core/inertial_terms.hpp"
#include "liwo/core/lm_solver.hpp"
#include "liwo/core/point_to_plane.hpp"
#include "liwo/tools/metrics.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"
#include "liwo/tools/trajectory.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

constexpr int64_t kMs = 1'000'000;

// One sweep's problem: circle motion with biased IMU, wheels 15 % too fast at the end (so the wheel Huber is in
// its linear region), and point-to-plane terms on random planes around the true interpolated pose, a tenth of
// them 0.3 m off their plane (beyond the 0.1 m point Huber).
struct SweepProblem {
  test::CircleMotion m;
  Eigen::Vector3d ba{0.06, -0.04, 0.05}, bg{0.003, -0.002, 0.004};
  int64_t t0 = 500 * kMs, t1 = 600 * kMs;
  std::vector<ImuSample> imu = m.imuSeries(0, 1000 * kMs, 5 * kMs, ba, bg);
  std::vector<WheelSample> wheel = [this] {
    std::vector<WheelSample> w = m.wheelSeries(2 * kMs, 1000 * kMs, 10 * kMs);
    for (WheelSample& s : w) {
      if (s.t_ns < 560 * kMs) continue;
      s.left_mps *= 1.15;
      s.right_mps *= 1.15;
    }
    return w;
  }();
  InertialTermsConfig cfg = [this] {
    InertialTermsConfig c;
    c.gravity_w = m.g_w;
    c.track_width_m = m.track_m;
    return c;
  }();
  NavState prev_end = m.state(t0, ba, bg);
  std::vector<PointPlaneTerm> points = [this] {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const NavState xb = m.state(t0, ba, bg), xe = m.state(t1, ba, bg);
    std::vector<PointPlaneTerm> out;
    for (int i = 0; i < 400; ++i) {
      PointPlaneTerm t;
      t.alpha = (i + 0.5) / 400.0;
      t.point_imu = Eigen::Vector3d(8 * u(rng), 8 * u(rng), 2 * u(rng));
      const Eigen::Quaterniond q = xb.q.slerp(t.alpha, xe.q);
      const Eigen::Vector3d pw = q * t.point_imu + (1 - t.alpha) * xb.p + t.alpha * xe.p;
      t.normal = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      t.d = -t.normal.dot(pw) + (i % 10 == 0 ? 0.3 : 0.0);
      t.scale = 30.0;
      out.push_back(t);
    }
    return out;
  }();

  // The perturbed start a bad prediction would give (30 cm, 3 deg, 0.5 m/s at the end).
  void start(StateBlocks& b, StateBlocks& e) const {
    NavState gb = m.state(t0, ba, bg), ge = m.state(t1, ba, bg);
    gb.p += Eigen::Vector3d(0.05, 0.05, -0.05);
    ge.p += Eigen::Vector3d(0.3, -0.2, 0.1);
    ge.q = ge.q * so3::expQ(Eigen::Vector3d(0.02, -0.03, 0.05));
    ge.v += Eigen::Vector3d(0.5, -0.3, 0.2);
    b = StateBlocks::fromState(gb);
    e = StateBlocks::fromState(ge);
  }
};

// Both backends on the same problem, from the same start, each with its own preintegration copy.
struct Backends {
  SweepProblem s;
  Mode mode;
  StateBlocks cb, ce, lb, le;  // Ceres' and LM's states
  Preintegration pre_c, pre_l;
  ceres::Problem problem;
  LmProblem lm;
  LmInertialTerms terms{lm};
  PointToPlaneBatchFactor points{s.points, 0.1};

  explicit Backends(Mode m)
      : mode(m),
        pre_c(s.imu, s.wheel, s.t0, s.t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), s.m.T_imu_wheel),
        pre_l(pre_c) {
    s.start(cb, ce);
    lb = cb;
    le = ce;
    addInertialWheelResiduals(problem, cb, ce, s.prev_end, &pre_c, wheelAt(s.wheel, s.t0), wheelAt(s.wheel, s.t1),
                              mode, s.cfg);
    problem.AddResidualBlock(new PointToPlaneBatchFactor(s.points, 0.1), nullptr, cb.p, cb.q, ce.p, ce.q);
    addInertialWheelTerms(terms, lb, le, s.prev_end, &pre_l, wheelAt(s.wheel, s.t0), wheelAt(s.wheel, s.t1), mode,
                          s.cfg);
    lm.add(&points, nullptr, {LmBlock::kPb, LmBlock::kQb, LmBlock::kPe, LmBlock::kQe});
  }

  std::vector<double*> ceresBlocks() { return {cb.p, cb.q, cb.v, cb.ba, cb.bg, ce.p, ce.q, ce.v, ce.ba, ce.bg}; }

  // Ceres' cost, gradient and J^T J (tangent, losses applied) at its current states, in LM's tangent order.
  void ceresLinearization(double& cost, Vector30d& g, Matrix30d& H) {
    ceres::Problem::EvaluateOptions eo;
    for (double* blk : ceresBlocks()) eo.parameter_blocks.push_back(blk);
    std::vector<double> grad;
    ceres::CRSMatrix J;
    ASSERT_TRUE(problem.Evaluate(eo, &cost, nullptr, &grad, &J));
    ASSERT_EQ(J.num_cols, kLmDim);
    g = Eigen::Map<const Vector30d>(grad.data());
    H.setZero();
    for (int r = 0; r < J.num_rows; ++r)
      for (int i = J.rows[r]; i < J.rows[r + 1]; ++i)
        for (int k = J.rows[r]; k < J.rows[r + 1]; ++k) H(J.cols[i], J.cols[k]) += J.values[i] * J.values[k];
  }
};

double maxRel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

TEST(LmSolver, SameCostGradientAndInformationAsCeresWithHuberActive) {
  for (const Mode mode : {Mode::kLio, Mode::kLiwo}) {
    Backends k(mode);
    double c_cost = 0.0, l_cost = 0.0;
    Vector30d c_g, l_g;
    Matrix30d c_H, l_H;
    k.ceresLinearization(c_cost, c_g, c_H);
    ASSERT_TRUE(k.lm.linearize(k.lb, k.le, l_H, l_g, l_cost));
    EXPECT_NEAR(l_cost, c_cost, 1e-12 * c_cost) << modeName(mode);
    EXPECT_LT(maxRel(l_g, c_g), 1e-12) << modeName(mode);
    EXPECT_LT(maxRel(l_H, c_H), 1e-12) << modeName(mode);
  }
}

TEST(LmSolver, WheelHuberIsActiveInTheTestProblem) {
  // Guards the test above: a loss that never leaves its quadratic region would not test the corrector.
  SweepProblem s;
  StateBlocks b, e;
  s.start(b, e);
  const std::optional<WheelSample> w = wheelAt(s.wheel, s.t1);
  ASSERT_TRUE(w);
  Preintegration pre(s.imu, s.wheel, s.t0, s.t1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                     s.m.T_imu_wheel);
  const WheelVelocityFactor f(w->speedMps(), pre.gyroAtEnd(), s.m.T_imu_wheel, s.cfg.noise.wheel_speed_sigma_mps,
                              s.cfg.noise.wheel_lateral_sigma_mps);
  Eigen::Vector3d r;
  const double* params[3] = {e.q, e.v, e.bg};
  ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
  EXPECT_GT(r.norm(), s.cfg.wheel_huber_sigmas);
}

TEST(LmSolver, ReachesTheSameOptimumAsCeres) {
  for (const Mode mode : {Mode::kLio, Mode::kLiwo}) {
    Backends k(mode);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    so.max_num_iterations = 100;
    so.function_tolerance = 1e-14;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-14;
    ceres::Solver::Summary cs;
    ceres::Solve(so, &k.problem, &cs);
    LmOptions lo;
    lo.max_iterations = 100;
    lo.function_tolerance = 1e-14;
    lo.gradient_tolerance = 1e-14;
    lo.parameter_tolerance = 1e-14;
    const LmSummary ls = k.lm.solve(k.lb, k.le, lo);
    ASSERT_FALSE(ls.failed);
    EXPECT_GT(ls.successful_steps, 2);
    std::printf("%s: ceres cost %.12g -> %.12g in %zu iterations; lm %.12g -> %.12g in %d (%d successful)\n",
                std::string(modeName(mode)).c_str(), cs.initial_cost, cs.final_cost, cs.iterations.size() - 1,
                ls.initial_cost, ls.final_cost, ls.iterations, ls.successful_steps);
    EXPECT_NEAR(ls.initial_cost, cs.initial_cost, 1e-12 * cs.initial_cost);
    EXPECT_NEAR(ls.final_cost, cs.final_cost, 1e-9 * cs.final_cost) << modeName(mode);
    for (const auto& [x, y] : {std::pair{&k.lb, &k.cb}, std::pair{&k.le, &k.ce}}) {
      const NavState a = x->toState(), c = y->toState();
      EXPECT_LT((a.p - c.p).norm(), 1e-7) << modeName(mode);
      EXPECT_LT(so3::logQ(c.q.conjugate() * a.q).norm(), 1e-8) << modeName(mode);
      EXPECT_LT((a.v - c.v).norm(), 1e-7) << modeName(mode);
      EXPECT_LT((a.ba - c.ba).norm(), 1e-7) << modeName(mode);
      EXPECT_LT((a.bg - c.bg).norm(), 1e-9) << modeName(mode);
    }
    // End-pose covariance: LM's marginal from its H against the inverse of Ceres' J^T J at Ceres' optimum.
    double c_cost = 0.0, l_cost = 0.0;
    Vector30d c_g, l_g;
    Matrix30d c_H, l_H;
    k.ceresLinearization(c_cost, c_g, c_H);
    ASSERT_TRUE(k.lm.linearize(k.lb, k.le, l_H, l_g, l_cost));
    Eigen::Matrix<double, 6, 6> P;
    ASSERT_TRUE(endPoseCovariance(l_H, k.lm.freeBlocks(), &P));
    const Eigen::Matrix<double, 6, 6> Pc = c_H.inverse().block<6, 6>(15, 15);
    EXPECT_LT(maxRel(P, Pc), 1e-6) << modeName(mode) << "\n" << P << "\nvs\n" << Pc;
  }
}

TEST(LmSolver, StopsAtTheDeadlineAndHoldsConstantBlocks) {
  Backends k(Mode::kLiwo);
  int64_t t = 0;
  const std::function<int64_t()> clock = [&t] { return t += 10; };
  LmOptions lo;
  lo.max_iterations = 50;
  lo.clock = &clock;
  lo.deadline_ns = 35;  // iteration 0 reads 10; iterations 1 and 2 read 20, 30; iteration 3 reads 40 > 35
  const LmSummary s = k.lm.solve(k.lb, k.le, lo);
  EXPECT_TRUE(s.budget_hit);
  EXPECT_EQ(s.iterations, 3);
  EXPECT_LT(s.final_cost, s.initial_cost);

  Backends h(Mode::kLiwo);
  h.lm.setConstant(LmBlock::kVe);
  const Eigen::Vector3d v0 = Eigen::Map<const Eigen::Vector3d>(h.le.v);
  const Eigen::Vector3d p0 = Eigen::Map<const Eigen::Vector3d>(h.le.p);
  const LmSummary s2 = h.lm.solve(h.lb, h.le, LmOptions{});
  EXPECT_FALSE(s2.failed);
  EXPECT_TRUE(Eigen::Map<const Eigen::Vector3d>(h.le.v) == v0);
  EXPECT_GT((Eigen::Map<const Eigen::Vector3d>(h.le.p) - p0).norm(), 0.05);
}

// The estimator with either backend on a simulated urban_loop drive, scored against the simulator's truth.
class LmBackendDrive : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() /
                                     ("liwo_core_lm_test_" + std::to_string(::getpid())));
    std::filesystem::remove_all(*dir_);
    sim::SimOptions opt;
    opt.seed = 1;
    opt.duration_s = 20.0;
    opt.out_dir = *dir_;
    opt.dbc_path = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
    opt.generator = "core lm solver test";
    sim::runSimulation(sim::loadScene("urban_loop"), opt);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
  }
  static double ate(Mode mode, SolverBackend backend, double* cpu_s) {
    RecordingReader rec(*dir_);
    EstimatorConfig cfg;
    cfg.mode = mode;
    cfg.solver.backend = backend;
    cfg.extrinsics = recordingExtrinsics(rec.manifest());
    Estimator est(cfg);
    const auto& imu = rec.imu();
    const auto& wheel = rec.wheel();
    std::size_t ni = 0, nw = 0;
    eval::Trajectory traj;
    Sweep sweep;
    *cpu_s = 0.0;
    while (rec.nextSweep(sweep)) {
      while (ni < imu.size() && (ni == 0 || imu[ni - 1].t_ns <= sweep.t_end_ns)) est.addImu(imu[ni++]);
      while (nw < wheel.size() && (nw == 0 || wheel[nw - 1].t_ns <= sweep.t_end_ns)) est.addWheel(wheel[nw++]);
      const std::clock_t c0 = std::clock();
      const SweepResult r = est.processSweep(sweep);
      *cpu_s += static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
      if (!r.accepted || r.status == EstimatorStatus::kInitialising) continue;
      traj.push_back({1e-9 * static_cast<double>(sweep.t_end_ns), r.state.end.p, r.state.end.q});
    }
    EXPECT_GT(traj.size(), 150u);
    return eval::evaluate(recordingGroundTruth(*dir_, OutputFrame::kImu), traj, eval::EvalOptions{}).ate.trans_m.rmse;
  }
  static std::filesystem::path* dir_;
};
std::filesystem::path* LmBackendDrive::dir_ = nullptr;

TEST_F(LmBackendDrive, AteNoWorseThanCeresInEveryMode) {
  for (const Mode mode : {Mode::kLidar, Mode::kLio, Mode::kLiwo}) {
    double cpu_c = 0.0, cpu_l = 0.0;
    const double ate_c = ate(mode, SolverBackend::kCeres, &cpu_c);
    const double ate_l = ate(mode, SolverBackend::kLm, &cpu_l);
    std::printf("%s: ATE ceres %.4f m (%.2f s CPU), lm %.4f m (%.2f s CPU)\n", std::string(modeName(mode)).c_str(),
                ate_c, cpu_c, ate_l, cpu_l);
    // Not worse beyond noise: 5 % or 2 mm, whichever is larger.
    EXPECT_LE(ate_l, std::max(ate_c * 1.05, ate_c + 0.002)) << modeName(mode);
  }
}

}  // namespace
}  // namespace liwo
