#pragma once
// IMU-odometer preintegration residual (paper eq. 11) between the begin state b and end state e of a sweep.
// With dt = t_e - t_b, g the gravity acceleration vector in world (about (0,0,-9.81); the paper's g^w has the
// opposite sign), bias-corrected increments alpha~, beta~, gamma~, eta~ (PreintegratedDelta::corrected*), and
// (R_ok, t_ok) = T_imu_wheel:
//   r_alpha = R_b^T (p_e - p_b - v_b dt - g dt^2 / 2) - alpha~(ba_b, bg_b)
//   r_beta  = R_b^T (v_e - v_b - g dt) - beta~(ba_b, bg_b)
//   r_theta = Log(gamma~(bg_b)^-1 R_b^T R_e)
//   r_eta   = R_b^T (p_e - p_b) - t_ok + R_b^T R_e t_ok - eta~(bg_b)        (only with eta)
//   r_ba    = ba_e - ba_b,   r_bg = bg_e - bg_b
// Rows: [alpha, beta, theta, eta, ba, bg] (18) or without eta (15); whitened by the symmetric square root of the
// inverse preintegration covariance (the matching 18x18 or 15x15 block). Parameter blocks, in order:
//   p_b[3], q_b[4], v_b[3], ba_b[3], bg_b[3], p_e[3], q_e[4], v_e[3], ba_e[3], bg_e[3].
#include <ceres/cost_function.h>

#include <Eigen/Core>

#include "liwo/core/preintegration.hpp"

namespace liwo {

class ImuOdometerFactor final : public ceres::CostFunction {
 public:
  // use_eta is ignored (false) when the preintegration has no wheel data.
  ImuOdometerFactor(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w, const Eigen::Vector3d& t_ok,
                    bool use_eta);
  // A placeholder (identity delta, no eta) for objects reused across sweeps through reset().
  ImuOdometerFactor();
  // The same as constructing anew, without allocation (the row count follows use_eta).
  void reset(const PreintegratedDelta& delta, const Eigen::Vector3d& gravity_w, const Eigen::Vector3d& t_ok,
             bool use_eta);

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

  bool usesEta() const { return use_eta_; }
  // Whitening of the rows: the top-left num_residuals() x num_residuals() block (fixed storage: no allocation).
  const Eigen::Matrix<double, 18, 18>& sqrtInformation() const { return sqrt_info_; }

 private:
  PreintegratedDelta delta_;
  Eigen::Vector3d g_;
  Eigen::Vector3d t_ok_;
  template <int N>
  bool evaluateRows(double const* const* parameters, double* residuals, double** jacobians) const;

  bool use_eta_;
  Eigen::Matrix<double, 18, 18> sqrt_info_;
};

}  // namespace liwo
