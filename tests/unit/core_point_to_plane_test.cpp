// Analytic Jacobians of the point-to-plane factor against central differences with right perturbations.
#include <gtest/gtest.h>

#include <random>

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

}  // namespace
}  // namespace liwo
