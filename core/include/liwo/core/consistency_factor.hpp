#pragma once
// Consistency residual (paper eq. 13): the begin state of the current sweep and the end state of the previous
// sweep describe the same instant, so they must agree. Rows (15):
//   r = S * [ p_b - p_prev ;  Log(q_prev^-1 q_b) ;  v_b - v_prev ;  ba_b - ba_prev ;  bg_b - bg_prev ]
// S = sqrtInformation(P), P the 15x15 prior covariance in the order [p, theta, v, ba, bg] (ideally the marginal
// covariance of the previous solution; otherwise consistencyCovariance()). The paper writes 2[q^-1 q]_xyz; Log is
// equal to first order and exact for large angles. Parameter blocks: p_b[3], q_b[4], v_b[3], ba_b[3], bg_b[3].
#include <ceres/problem.h>
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <optional>

#include "liwo/core/manifold.hpp"
#include "liwo/core/types.hpp"

namespace liwo {

using Matrix15d = Eigen::Matrix<double, 15, 15>;
using Vector15d = Eigen::Matrix<double, 15, 1>;

// Diagonal prior covariance from per-block sigmas (m, rad, m/s, m/s^2, rad/s).
Matrix15d consistencyCovariance(double sigma_p_m, double sigma_q_rad, double sigma_v_mps, double sigma_ba_mps2,
                                double sigma_bg_radps);

// Marginal covariance [p, theta, v, ba, bg] of one state after a solve (the consistency prior of the next sweep).
// Blocks absent from the problem (or constant) take their rows from `fallback`; nullopt if the problem is rank
// deficient in the present blocks. Evaluates the whole problem's Jacobian once (dense SVD of the state blocks).
std::optional<Matrix15d> stateMarginalCovariance(ceres::Problem& problem, const StateBlocks& x,
                                                 const Matrix15d& fallback);

class ConsistencyFactor final : public ceres::SizedCostFunction<15, 3, 4, 3, 3, 3> {
 public:
  ConsistencyFactor(const NavState& prev_end, const Matrix15d& covariance);
  // The same as constructing anew, without allocation (for objects reused across sweeps).
  void reset(const NavState& prev_end, const Matrix15d& covariance);

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

  // Whitened residual of a state, for diagnostics and tests.
  Vector15d residual(const StateBlocks& begin) const;

 private:
  NavState prev_;
  Matrix15d sqrt_info_;
};

}  // namespace liwo
