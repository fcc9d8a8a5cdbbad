// Analytic Jacobians of the point-to-plane factor against central differences with right perturbations.
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <tuple>

#include "liwo/core/manifold.hpp"
#include "liwo/core/point_to_plane.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

Eigen::Quaterniond randomRotation(std::mt19937& rng, double max_angle) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Vector3d w(u(rng), u(rng), u(rng));
  return so3::expQ(w.normalized() * max_angle * std::abs(u(rng)));
}

double evalResidual(const PointToPlaneFactor& f, const double* pb, const double* qb, const double* pe,
                    const double* qe) {
  const double* params[4] = {pb, qb, pe, qe};
  double r = 0;
  f.Evaluate(params, &r, nullptr);
  return r;
}

TEST(PointToPlane, AnalyticJacobianMatchesCentralDifferences) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double alphas[] = {0.0, 1.0, 0.3, 0.5, 0.9};
  for (int trial = 0; trial < 20; ++trial) {
    for (const double alpha : alphas) {
      StateBlocks b, e;
      const Eigen::Quaterniond qb0 = randomRotation(rng, 3.0);
      const Eigen::Quaterniond qe0 =
          qb0 * randomRotation(rng, trial < 10 ? 0.3 : 2.5);  // small and large relative
      Eigen::Map<Eigen::Quaterniond>(b.q) = qb0;
      Eigen::Map<Eigen::Quaterniond>(e.q) = qe0;
      for (int i = 0; i < 3; ++i) {
        b.p[i] = 5 * u(rng);
        e.p[i] = 5 * u(rng);
      }
      const Eigen::Vector3d y(10 * u(rng), 10 * u(rng), 2 * u(rng));
      const Eigen::Vector3d n = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      const PointToPlaneFactor f(y, alpha, n, 0.7 * u(rng), 1.3);

      double J[4][4] = {};
      double* jac[4] = {J[0], J[1], J[2], J[3]};
      const double* params[4] = {b.p, b.q, e.p, e.q};
      double r = 0;
      ASSERT_TRUE(f.Evaluate(params, &r, jac));
      EXPECT_NEAR(r, 1.3 * f.distance(b.p, b.q, e.p, e.q), 1e-12);

      const double h = 1e-6;
      for (int blk = 0; blk < 4; ++blk) {
        const bool is_q = (blk % 2) == 1;
        EXPECT_EQ(is_q ? J[blk][3] : 0.0, 0.0);
        for (int k = 0; k < 3; ++k) {
          StateBlocks bp = b, bm = b, ep = e, em = e;
          StateBlocks& sp = blk < 2 ? bp : ep;
          StateBlocks& sm = blk < 2 ? bm : em;
          if (is_q) {
            Eigen::Vector3d d = Eigen::Vector3d::Zero();
            d(k) = h;
            const Eigen::Quaterniond q0 = Eigen::Map<const Eigen::Quaterniond>(sp.q);
            Eigen::Map<Eigen::Quaterniond>(sp.q) = q0 * so3::expQ(d);
            Eigen::Map<Eigen::Quaterniond>(sm.q) = q0 * so3::expQ(-d);
          } else {
            sp.p[k] += h;
            sm.p[k] -= h;
          }
          const double num =
              (evalResidual(f, bp.p, bp.q, ep.p, ep.q) - evalResidual(f, bm.p, bm.q, em.p, em.q)) / (2 * h);
          EXPECT_NEAR(J[blk][k], num, 1e-5 * (1.0 + std::abs(num)))
              << "trial " << trial << " alpha " << alpha << " block " << blk << " col " << k;
        }
      }
    }
  }
}

TEST(PointToPlane, EndpointsUseTheEndpointPoses) {
  StateBlocks b, e;
  e.p[0] = 2.0;
  Eigen::Map<Eigen::Quaterniond>(e.q) = so3::expQ(Eigen::Vector3d(0, 0, 0.5));
  const Eigen::Vector3d y(1, 0, 0), n(1, 0, 0);
  const PointToPlaneFactor f0(y, 0.0, n, 0.0, 1.0), f1(y, 1.0, n, 0.0, 1.0);
  EXPECT_NEAR(f0.distance(b.p, b.q, e.p, e.q), 1.0, 1e-12);
  EXPECT_NEAR(f1.distance(b.p, b.q, e.p, e.q), 2.0 + std::cos(0.5), 1e-12);
}

TEST(PointToPlane, FitPlaneRecoversAPlaneAndRejectsDegenerateSets) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j) pts.emplace_back(0.2 * i, 0.2 * j, 1.5);
  const PlaneFit f = fitPlane(pts.data(), pts.size());
  ASSERT_TRUE(f.valid);
  EXPECT_NEAR(std::abs(f.normal.z()), 1.0, 1e-9);
  EXPECT_NEAR(f.normal.dot(Eigen::Vector3d(3, -4, 1.5)) + f.d, 0.0, 1e-9);
  EXPECT_GT(f.planarity, 0.3);
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 10; ++i) line.emplace_back(0.1 * i, 0, 0);
  EXPECT_LT(fitPlane(line.data(), line.size()).planarity, 1e-6);
  EXPECT_FALSE(fitPlane(pts.data(), 2).valid);
  std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(fitPlane(same.data(), same.size()).valid);
}

// A random sweep-like problem: points on three planes seen from a moving pose, with a share of outliers so that
// both branches of the Huber loss are exercised.
std::vector<PointPlaneTerm> randomTerms(std::mt19937& rng, std::size_t n, const StateBlocks& b,
                                        const StateBlocks& e) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d normals[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d(0, 1, 0.2).normalized(),
                                      Eigen::Vector3d(0.1, 0, 1).normalized()};
  std::vector<PointPlaneTerm> terms;
  for (std::size_t i = 0; i < n; ++i) {
    PointPlaneTerm t;
    t.alpha = 0.5 * (u(rng) + 1.0);
    t.point_imu = Eigen::Vector3d(15 * u(rng), 15 * u(rng), 3 * u(rng));
    t.normal = normals[i % 3];
    const PointToPlaneFactor f(t.point_imu, t.alpha, t.normal, 0.0, 1.0);
    const double noise = i % 7 == 0 ? 0.8 * u(rng) : 0.02 * u(rng);  // every 7th is an outlier
    t.d = -f.distance(b.p, b.q, e.p, e.q) + noise;                   // the true poses see it at `noise`
    t.scale = 10.0 + 20.0 * (0.5 * (u(rng) + 1.0));
    terms.push_back(t);
  }
  return terms;
}

struct TwoProblems {
  ceres::Problem single, batch;
  StateBlocks b1, e1, b2, e2;
};

void build(TwoProblems& tp, const std::vector<PointPlaneTerm>& terms, double huber_m) {
  for (auto [prob, b, e] : {std::tuple{&tp.single, &tp.b1, &tp.e1}, std::tuple{&tp.batch, &tp.b2, &tp.e2}}) {
    prob->AddParameterBlock(b->p, 3);
    prob->AddParameterBlock(b->q, 4, new RightQuaternionManifold);
    prob->AddParameterBlock(e->p, 3);
    prob->AddParameterBlock(e->q, 4, new RightQuaternionManifold);
  }
  for (const PointPlaneTerm& t : terms)
    tp.single.AddResidualBlock(new PointToPlaneFactor(t.point_imu, t.alpha, t.normal, t.d, t.scale),
                               new ceres::HuberLoss(huber_m * t.scale), tp.b1.p, tp.b1.q, tp.e1.p, tp.e1.q);
  tp.batch.AddResidualBlock(new PointToPlaneBatchFactor(terms, huber_m), nullptr, tp.b2.p, tp.b2.q, tp.e2.p,
                            tp.e2.q);
}

TEST(PointToPlane, BatchHasTheCostAndGradientOfHuberWrappedSingleFactors) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    StateBlocks b, e;
    Eigen::Map<Eigen::Quaterniond>(b.q) = randomRotation(rng, 3.0);
    Eigen::Map<Eigen::Quaterniond>(e.q) = Eigen::Map<Eigen::Quaterniond>(b.q) * randomRotation(rng, 0.2);
    for (int i = 0; i < 3; ++i) {
      b.p[i] = 5 * u(rng);
      e.p[i] = b.p[i] + u(rng);
    }
    TwoProblems tp;
    tp.b1 = tp.b2 = b;
    tp.e1 = tp.e2 = e;
    // Evaluated away from the true poses, so that residuals are spread over both Huber branches.
    tp.b1.p[0] = tp.b2.p[0] = b.p[0] + 0.05;
    tp.e1.p[1] = tp.e2.p[1] = e.p[1] - 0.07;
    build(tp, randomTerms(rng, 300, b, e), 0.1);
    double c1 = 0, c2 = 0;
    std::vector<double> g1, g2;
    ASSERT_TRUE(tp.single.Evaluate({}, &c1, nullptr, &g1, nullptr));
    ASSERT_TRUE(tp.batch.Evaluate({}, &c2, nullptr, &g2, nullptr));
    EXPECT_GT(c1, 0.0);
    EXPECT_NEAR(c2, c1, 1e-9 * c1);
    ASSERT_EQ(g1.size(), g2.size());
    for (std::size_t k = 0; k < g1.size(); ++k) EXPECT_NEAR(g2[k], g1[k], 1e-8 * (1.0 + std::abs(g1[k]))) << k;
  }
}

TEST(PointToPlane, BatchReachesTheSameOptimumAsSingleFactors) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    StateBlocks b, e;
    Eigen::Map<Eigen::Quaterniond>(b.q) = randomRotation(rng, 1.0);
    Eigen::Map<Eigen::Quaterniond>(e.q) = Eigen::Map<Eigen::Quaterniond>(b.q) * randomRotation(rng, 0.1);
    for (int i = 0; i < 3; ++i) {
      b.p[i] = u(rng);
      e.p[i] = b.p[i] + u(rng);
    }
    TwoProblems tp;
    tp.b1 = tp.b2 = b;
    tp.e1 = tp.e2 = e;
    const std::vector<PointPlaneTerm> terms = randomTerms(rng, 600, b, e);
    for (StateBlocks* s : {&tp.b1, &tp.b2}) s->p[2] += 0.1;  // start 10 cm and ~1 degree off
    for (StateBlocks* s : {&tp.e1, &tp.e2}) {
      s->p[0] -= 0.1;
      Eigen::Map<Eigen::Quaterniond>(s->q) = Eigen::Map<Eigen::Quaterniond>(s->q) * so3::expQ({0.0, 0.0, 0.02});
    }
    build(tp, terms, 0.1);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    so.max_num_iterations = 50;
    so.function_tolerance = 1e-14;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-12;
    ceres::Solver::Summary s1, s2;
    ceres::Solve(so, &tp.single, &s1);
    ceres::Solve(so, &tp.batch, &s2);
    ASSERT_TRUE(s1.IsSolutionUsable() && s2.IsSolutionUsable());
    EXPECT_NEAR(s2.final_cost, s1.final_cost, 1e-7 * s1.final_cost);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(tp.b2.p[i], tp.b1.p[i], 1e-6);
      EXPECT_NEAR(tp.e2.p[i], tp.e1.p[i], 1e-6);
    }
    const auto angle = [](const double* qa, const double* qb) {
      return so3::logQ(Eigen::Map<const Eigen::Quaterniond>(qa).conjugate() *
                       Eigen::Map<const Eigen::Quaterniond>(qb))
          .norm();
    };
    EXPECT_LT(angle(tp.b1.q, tp.b2.q), 1e-7);
    EXPECT_LT(angle(tp.e1.q, tp.e2.q), 1e-7);
    EXPECT_LT(std::abs(tp.e2.p[0] - e.p[0]), 0.02);  // and that optimum is near the truth
  }
}

}  // namespace
}  // namespace liwo
