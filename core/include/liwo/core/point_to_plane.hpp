#pragma once
// Paper eq. (10): the point-to-plane residual of one LiDAR point against a plane fitted to its 20 map neighbours,
// with the point's pose interpolated between the sweep's begin and end poses by its time fraction alpha.
#include <ceres/cost_function.h>
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <vector>

namespace liwo {

// A plane n^T x + d = 0 (|n| = 1) fitted by PCA, with CT-ICP's planarity a2D = (s2 - s3) / s1, where s1 >= s2 >=
// s3 are the square roots of the covariance eigenvalues (1 for a perfect plane, 0 for a line or a blob).
struct PlaneFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double d = 0.0;
  double planarity = 0.0;
  double thickness_m = 0.0;  // s3: the RMS distance of the points from the plane
  bool valid = false;
};

// Fits a plane to `n` points (needs n >= 3 and a non-degenerate spread).
PlaneFit fitPlane(const Eigen::Vector3d* points, std::size_t n);

// Residual r = s * (n^T p_w + d), s = planarity weight / sqrt(P_L), over the blocks (p_b[3], q_b[4], p_e[3],
// q_e[4]) of liwo's StateBlocks convention (q xyzw, right perturbation, Jacobian w.r.t. δ in the first 3 of 4
// columns).
//
//   y     = T_imu_lidar * x_lidar                (the extrinsic is applied once, in the constructor's caller)
//   t_p   = (1 - a) t_b + a t_e
//   φ     = Log(q_b^-1 q_e),  q_p = q_b Exp(a φ)  (this is exactly slerp along the shortest arc, eq. 3)
//   p_w   = R_p y + t_p
// Analytic Jacobians (right perturbations q_b Exp(δb), q_e Exp(δe); Jr = right Jacobian of SO(3)):
//   ∂r/∂t_b = s (1 - a) n^T,       ∂r/∂t_e = s a n^T
//   ∂θ_p/∂δb = Exp(a φ)^T - a Jr(a φ) Jr^-1(φ) Exp(φ)^T,   ∂θ_p/∂δe = a Jr(a φ) Jr^-1(φ)
//   ∂r/∂δ   = -s n^T R_p [y]x ∂θ_p/∂δ
// These are exact to first order in δ (no small-angle assumption on φ); at a = 0 they reduce to (I, 0) and at a =
// 1 to (0, I). The unit test checks them against central differences.
class PointToPlaneFactor final : public ceres::SizedCostFunction<1, 3, 4, 3, 4> {
 public:
  PointToPlaneFactor(const Eigen::Vector3d& point_imu, double alpha, const Eigen::Vector3d& normal, double d,
                     double scale);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

  // The metric distance n^T p_w + d for given poses (no scale), used for gating and reporting.
  double distance(const double* p_b, const double* q_b, const double* p_e, const double* q_e) const;

 private:
  Eigen::Vector3d y_;
  double alpha_;
  Eigen::Vector3d n_;
  double d_;
  double s_;
};

// One point-to-plane term of the batch below: the inputs of PointToPlaneFactor.
struct PointPlaneTerm {
  Eigen::Vector3d point_imu;
  double alpha;
  Eigen::Vector3d normal;
  double d;
  double scale;
};

// All point-to-plane residuals of a sweep as ONE Ceres block over (p_b, q_b, p_e, q_e), with the Huber loss of
// threshold huber_m on the metric distance folded in. Same cost and gradient as N PointToPlaneFactor blocks each
// wrapped in ceres::HuberLoss(huber_m * scale) (so the same optimum), without Ceres' per-block overhead, and with
// Log(q_b^-1 q_e) and Jr^-1 computed once per evaluation instead of once per point.
//   inlier  (|dist| <= huber_m): r_i' = r_i, J_i' = J_i
//   outlier (|dist| >  huber_m): r_i' = sign(r_i) sqrt(rho_i), rho_i = 2 δ_i |r_i| - δ_i^2 (δ_i = huber_m * s_i),
//                                J_i' = δ_i / |r_i'| J_i, so r_i'^2 = rho_i and d(r_i'^2) = rho_i'(r_i^2)
//                                d(r_i^2).
class PointToPlaneBatchFactor final : public ceres::CostFunction {
 public:
  PointToPlaneBatchFactor(std::vector<PointPlaneTerm> terms, double huber_m);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

  // Reuse across sweeps without allocation once the capacity suffices: clear(), then add() each term.
  void clear();
  void add(const PointPlaneTerm& t);
  void reserve(std::size_t n) { terms_.reserve(n); }

 private:
  std::vector<PointPlaneTerm> terms_;
  double huber_m_;
};

}  // namespace liwo
