#pragma once
// A hand-written Levenberg-Marquardt solver over the two states of a sweep (x_b, x_e), the estimator's
// allocation-free alternative to ceres::Solve (SolverConfig::backend). It calls the same cost functions'
// Evaluate() with preallocated buffers, so residuals and analytic Jacobians are shared with the Ceres backend.
//
// Tangent: 30 dims, [p_b θ_b v_b ba_b bg_b p_e θ_e v_e ba_e bg_e], 3 each; θ is the right perturbation
// q ⊕ δ = q Exp(δ) of manifold.hpp, whose PlusJacobian is [I3; 0], so a quaternion block's tangent Jacobian is the
// first three of its four ambient columns.
// Losses: applied exactly as Ceres' Corrector does (ceres/internal/corrector.cc): cost 0.5 rho(s), s = |r|^2;
//   r' = sqrt(rho') / (1 - a) r,  J' = sqrt(rho') (I - a r r^T / s) J,  a = 1 - sqrt(1 + 2 s rho'' / rho')
// (a = 0 when rho'' <= 0, e.g. Huber), then H = J'^T J', g = J'^T r'.
// Iteration: Ceres' trust-region LM with its defaults: Jacobi column scaling 1 / (1 + |J_col|), damping
// diag(J_s^T J_s) / radius (clamped to [1e-6, 1e32]), initial radius 1e4, a step is accepted when
// (actual / predicted cost decrease) > 1e-3, radius *= 1 / max(1/3, 1 - (2 rho - 1)^3) on success and /= 2, 4, 8
// ... on failure; stops on the function (1e-6), gradient (1e-10) and parameter (1e-8) tolerances, at
// max_iterations (counted as Ceres counts them, failed steps included), or when the injected clock passes the
// deadline (checked after every iteration, as the estimator's budget callback did with Ceres).
#include <ceres/cost_function.h>
#include <ceres/loss_function.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <optional>
#include <vector>

#include "liwo/core/consistency_factor.hpp"
#include "liwo/core/imu_odometer_factor.hpp"
#include "liwo/core/inertial_terms.hpp"
#include "liwo/core/manifold.hpp"
#include "liwo/core/wheel_velocity_factor.hpp"
#include "liwo/core/wheel_yaw_rate_factor.hpp"

namespace liwo {

inline constexpr int kLmDim = 30;
using Matrix30d = Eigen::Matrix<double, kLmDim, kLmDim>;
using Vector30d = Eigen::Matrix<double, kLmDim, 1>;

// The ten parameter blocks in StateBlocks order (begin, then end); tangent offset = 3 * index.
enum class LmBlock : int { kPb, kQb, kVb, kBab, kBgb, kPe, kQe, kVe, kBae, kBge };

struct LmOptions {
  int max_iterations = 4;
  double function_tolerance = 1e-6;  // Ceres' defaults from here on
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  double initial_trust_region_radius = 1e4;
  double max_trust_region_radius = 1e16;
  double min_trust_region_radius = 1e-32;
  double min_relative_decrease = 1e-3;
  double min_lm_diagonal = 1e-6;
  double max_lm_diagonal = 1e32;
  const std::function<int64_t()>* clock = nullptr;  // with deadline_ns > 0: stop once clock() passes it
  int64_t deadline_ns = 0;
};

struct LmSummary {
  int iterations = 0;  // as Ceres' summary.iterations.size() - 1 (failed steps count)
  int successful_steps = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  bool converged = false;   // a tolerance was reached
  bool budget_hit = false;  // stopped by the deadline
  bool failed = false;      // a cost function failed (or was not finite) at the start: states untouched
};

class LmProblem {
 public:
  static constexpr int kMaxResidualBlocks = 16;

  LmProblem();
  // Removes every residual block and constant flag (buffers keep their capacity).
  void clear();
  // Adds a residual block over `blocks` (in the cost function's parameter order). `cost` and `loss` (may be null)
  // are not owned and must outlive the solve. More than kMaxResidualBlocks blocks is a programming error (throws).
  void add(const ceres::CostFunction* fn, const ceres::LossFunction* loss, std::initializer_list<LmBlock> blocks);
  // Holds a block at its value (as ceres::Problem::SetParameterBlockConstant).
  void setConstant(LmBlock b);
  // Optimised: used by some residual block and not constant.
  bool isFree(LmBlock b) const;
  std::array<bool, 10> freeBlocks() const;
  // Buffer capacity for residual blocks of up to `rows` rows (larger ones grow the buffers once: an allocation).
  void reserveRows(std::size_t rows);
  // How often a buffer had to grow since construction (each growth is one allocation per buffer).
  uint64_t bufferGrowths() const { return growths_; }

  LmSummary solve(StateBlocks& b, StateBlocks& e, const LmOptions& options);

  // Gauss-Newton information H = J'^T J' and gradient g = J'^T r' at (b, e) with the losses applied; rows and
  // columns of blocks that are not free are zero. False if a cost function failed or was not finite.
  bool linearize(const StateBlocks& b, const StateBlocks& e, Matrix30d& H, Vector30d& g, double& total);
  // Total cost sum 0.5 rho(|r|^2) at (b, e).
  bool cost(const StateBlocks& b, const StateBlocks& e, double& total);

 private:
  struct Residual {
    const ceres::CostFunction* cost = nullptr;
    const ceres::LossFunction* loss = nullptr;
    std::array<LmBlock, 10> blocks{};
    int num_blocks = 0;
  };
  bool evaluate(const StateBlocks& b, const StateBlocks& e, Matrix30d* H, Vector30d* g, double& total);
  void ensureRows(std::size_t rows);

  std::array<Residual, kMaxResidualBlocks> res_{};
  int num_res_ = 0;
  std::array<bool, 10> constant_{};
  std::array<bool, 10> used_{};
  std::vector<double> r_;                    // residuals of one block
  std::array<std::vector<double>, 10> jac_;  // its Jacobian per parameter position, row-major rows x ambient
  std::size_t rows_capacity_ = 0;
  uint64_t growths_ = 0;
};

// The inertial/wheel terms (addInertialWheelTerms) for an LmProblem: the factor objects live here and are reset
// per solve, the Huber losses are kept per threshold (no allocation once built). Adds to `lm` on every call.
class LmInertialTerms final : public InertialTermSink {
 public:
  explicit LmInertialTerms(LmProblem& lm) : lm_(&lm) {}
  void consistency(const NavState& prev_end, const Matrix15d& covariance) override {
    consistency_.reset(prev_end, covariance);
    lm_->add(&consistency_, nullptr, {LmBlock::kPb, LmBlock::kQb, LmBlock::kVb, LmBlock::kBab, LmBlock::kBgb});
  }
  bool imu(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w, const Eigen::Vector3d& t_ok,
           bool want_eta, double huber) override {
    imu_.reset(delta, gravity_w, t_ok, want_eta);
    lm_->add(&imu_, loss(imu_loss_, huber),
             {LmBlock::kPb, LmBlock::kQb, LmBlock::kVb, LmBlock::kBab, LmBlock::kBgb, LmBlock::kPe, LmBlock::kQe,
              LmBlock::kVe, LmBlock::kBae, LmBlock::kBge});
    return imu_.usesEta();
  }
  void wheelVelocity(bool at_begin, double speed_mps, const Eigen::Vector3d& gyro_radps,
                     const Eigen::Isometry3d& T_imu_wheel, double sigma_forward_mps, double sigma_lateral_mps,
                     double huber) override {
    WheelVelocityFactor& f = wheel_velocity_[at_begin ? 0 : 1];
    f.reset(speed_mps, gyro_radps, T_imu_wheel, sigma_forward_mps, sigma_lateral_mps);
    if (at_begin) {
      lm_->add(&f, loss(wheel_loss_, huber), {LmBlock::kQb, LmBlock::kVb, LmBlock::kBgb});
    } else {
      lm_->add(&f, loss(wheel_loss_, huber), {LmBlock::kQe, LmBlock::kVe, LmBlock::kBge});
    }
  }
  void yawRate(bool at_begin, const WheelSample& wheel, double track_width_m, const Eigen::Vector3d& gyro_radps,
               const Eigen::Isometry3d& T_imu_wheel, double sigma_radps, double huber) override {
    WheelYawRateFactor& f = yaw_rate_[at_begin ? 0 : 1];
    f.reset(wheel, track_width_m, gyro_radps, T_imu_wheel, sigma_radps);
    lm_->add(&f, loss(wheel_loss_, huber), {at_begin ? LmBlock::kBgb : LmBlock::kBge});
  }

 private:
  struct Huber {
    double threshold = 0.0;
    std::optional<ceres::HuberLoss> loss;
  };
  static const ceres::LossFunction* loss(Huber& h, double threshold) {
    if (!(threshold > 0.0)) return nullptr;
    if (!h.loss || h.threshold != threshold) {
      h.loss.emplace(threshold);
      h.threshold = threshold;
    }
    return &*h.loss;
  }

  LmProblem* lm_;
  ConsistencyFactor consistency_{NavState{}, Matrix15d::Identity()};
  ImuOdometerFactor imu_;
  WheelVelocityFactor wheel_velocity_[2] = {
      {0.0, Eigen::Vector3d::Zero(), Eigen::Isometry3d::Identity(), 1.0, 1.0},
      {0.0, Eigen::Vector3d::Zero(), Eigen::Isometry3d::Identity(), 1.0, 1.0}};
  WheelYawRateFactor yaw_rate_[2] = {
      {WheelSample{}, 1.0, Eigen::Vector3d::Zero(), Eigen::Isometry3d::Identity(), 1.0},
      {WheelSample{}, 1.0, Eigen::Vector3d::Zero(), Eigen::Isometry3d::Identity(), 1.0}};
  Huber imu_loss_, wheel_loss_;
};

// Marginal covariance of the end pose [p_e, θ_e] from the information of all free blocks (begin state and the
// other end blocks marginalised: the block of H^-1, i.e. the inverse of the Schur complement). Non-free
// dimensions are decoupled first. False if H is not positive definite on the free dimensions.
bool endPoseCovariance(const Matrix30d& H, const std::array<bool, 10>& free_blocks,
                       Eigen::Matrix<double, 6, 6>* covariance);

}  // namespace liwo
