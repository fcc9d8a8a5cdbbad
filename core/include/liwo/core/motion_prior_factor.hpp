#pragma once
// Lidar mode's weak constant-velocity prior on the begin-to-end motion of the sweep, in the begin frame:
//   r = [ (R_b^T (p_e - p_b) - dp) / sigma_p ;  Log(dq^-1 q_b^-1 q_e) / sigma_q ]
// Jacobians in liwo's right-perturbation convention (manifold.hpp), u = R_b^T (p_e - p_b), q_be = q_b^-1 q_e:
//   dr_p/dp_b = -R_b^T/sp,  dr_p/dθ_b = [u]x/sp,  dr_p/dp_e = R_b^T/sp,
//   dr_q/dθ_b = -Jr^-1(r_q) R_be^T/sq,  dr_q/dθ_e = Jr^-1(r_q)/sq.  Blocks: p_b[3], q_b[4], p_e[3], q_e[4].
// It keeps the end pose defined in geometric degeneracy (a tunnel), where LiDAR alone cannot.
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace liwo {

class MotionPriorFactor final : public ceres::SizedCostFunction<6, 3, 4, 3, 4> {
 public:
  MotionPriorFactor(const Eigen::Vector3d& dp, const Eigen::Quaterniond& dq, double sigma_p, double sigma_q) {
    reset(dp, dq, sigma_p, sigma_q);
  }
  // The same as constructing anew, without allocation (for objects reused across sweeps).
  void reset(const Eigen::Vector3d& dp, const Eigen::Quaterniond& dq, double sigma_p, double sigma_q) {
    dp_ = dp;
    dq_inv_ = dq.conjugate();
    wp_ = 1.0 / sigma_p;
    wq_ = 1.0 / sigma_q;
  }

  bool Evaluate(double const* const* x, double* residuals, double** jac) const override;

 private:
  Eigen::Vector3d dp_;
  Eigen::Quaterniond dq_inv_;
  double wp_, wq_;
};

}  // namespace liwo
