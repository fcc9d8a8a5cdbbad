#pragma once
// The Ceres backend's helpers of the estimator (SolverBackend::kCeres, the reference the LM is tested against):
// the time-budget callback and the end-pose covariance of the last problem. Private to core/src.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <cstdint>

#include "liwo/core/estimator.hpp"
#include "liwo/core/manifold.hpp"

namespace liwo {

// Stops Ceres once the injected clock passes the deadline; the state is then the last accepted iterate.
class BudgetCallback final : public ceres::IterationCallback {
 public:
  BudgetCallback(const Estimator::Clock& clock, int64_t deadline_ns) : clock_(clock), deadline_ns_(deadline_ns) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& /*s*/) override {
    if (clock_ && deadline_ns_ > 0 && clock_() > deadline_ns_) {
      hit = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool hit = false;

 private:
  const Estimator::Clock& clock_;
  int64_t deadline_ns_;
};

// Ceres backend: covariance of the end pose, (J^T J)^-1 of the last problem over [p_b, θ_b, p_e, θ_e, the free
// rest]; `fallback` when the Jacobian cannot be formed or inverted.
Eigen::Matrix<double, 6, 6> ceresEndCovariance(ceres::Problem& problem, StateBlocks& b, StateBlocks& e,
                                               const Eigen::Matrix<double, 6, 6>& fallback);

}  // namespace liwo
