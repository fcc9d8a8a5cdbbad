#include "liwo/core/consistency_factor.hpp"

#include <ceres/covariance.h>

#include <utility>
#include <vector>

#include "liwo/core/noise.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {

Matrix15d consistencyCovariance(double sigma_p_m, double sigma_q_rad, double sigma_v_mps, double sigma_ba_mps2,
                                double sigma_bg_radps) {
  Vector15d d;
  d << Eigen::Vector3d::Constant(sigma_p_m * sigma_p_m), Eigen::Vector3d::Constant(sigma_q_rad * sigma_q_rad),
      Eigen::Vector3d::Constant(sigma_v_mps * sigma_v_mps),
      Eigen::Vector3d::Constant(sigma_ba_mps2 * sigma_ba_mps2),
      Eigen::Vector3d::Constant(sigma_bg_radps * sigma_bg_radps);
  return d.asDiagonal();
}

std::optional<Matrix15d> stateMarginalCovariance(ceres::Problem& problem, const StateBlocks& x,
                                                 const Matrix15d& fallback) {
  const double* blocks[5] = {x.p, x.q, x.v, x.ba, x.bg};
  std::vector<const double*> present;
  std::vector<int> offset;  // row of each present block in the 15-vector
  for (int k = 0; k < 5; ++k) {
    double* b = const_cast<double*>(blocks[k]);
    if (problem.HasParameterBlock(b) && !problem.IsParameterBlockConstant(b)) {
      present.push_back(blocks[k]);
      offset.push_back(3 * k);
    }
  }
  Matrix15d out = Matrix15d::Zero();
  for (int k = 0; k < 5; ++k) out.block<3, 3>(3 * k, 3 * k) = fallback.block<3, 3>(3 * k, 3 * k);
  if (present.empty()) return out;

  ceres::Covariance::Options opt;
  opt.algorithm_type = ceres::DENSE_SVD;  // tiny: at most 15 tangent dimensions requested
  opt.null_space_rank = 0;                // rank deficient -> Compute fails -> nullopt, never a zero variance
  ceres::Covariance cov(opt);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (size_t i = 0; i < present.size(); ++i) {
    for (size_t j = i; j < present.size(); ++j) pairs.emplace_back(present[i], present[j]);
  }
  if (!cov.Compute(pairs, &problem)) return std::nullopt;
  const int n = 3 * static_cast<int>(present.size());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> C(n, n);
  if (!cov.GetCovarianceMatrixInTangentSpace(present, C.data())) return std::nullopt;
  if (!C.allFinite()) return std::nullopt;
  for (size_t i = 0; i < present.size(); ++i) {
    for (size_t j = 0; j < present.size(); ++j) {
      out.block<3, 3>(offset[i], offset[j]) = C.block<3, 3>(3 * static_cast<int>(i), 3 * static_cast<int>(j));
    }
  }
  return out;
}

ConsistencyFactor::ConsistencyFactor(const NavState& prev_end, const Matrix15d& covariance) {
  reset(prev_end, covariance);
}

void ConsistencyFactor::reset(const NavState& prev_end, const Matrix15d& covariance) {
  prev_ = prev_end;
  prev_.q.normalize();
  sqrt_info_ = sqrtInformation<15>(covariance);
}

bool ConsistencyFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> p(parameters[0]);
  const Eigen::Map<const Eigen::Quaterniond> q(parameters[1]);
  const Eigen::Map<const Eigen::Vector3d> v(parameters[2]);
  const Eigen::Map<const Eigen::Vector3d> ba(parameters[3]);
  const Eigen::Map<const Eigen::Vector3d> bg(parameters[4]);

  Vector15d e;
  const Eigen::Vector3d e_q = so3::logQ(prev_.q.conjugate() * q.normalized());
  e << p - prev_.p, e_q, v - prev_.v, ba - prev_.ba, bg - prev_.bg;
  Eigen::Map<Vector15d> r(residuals);
  r = sqrt_info_ * e;
  if (jacobians == nullptr) return true;

  // Raw Jacobian is identity per block except the rotation rows: d Log(q_prev^-1 q Exp(d)) / dd = Jr^-1(e_q).
  for (int k = 0; k < 5; ++k) {
    if (jacobians[k] == nullptr) continue;
    const int row0 = 3 * k;
    if (k == 1) {
      Eigen::Map<Eigen::Matrix<double, 15, 4, Eigen::RowMajor>> J(jacobians[k]);
      J.setZero();
      J.leftCols<3>() = sqrt_info_.middleCols<3>(row0) * so3::rightJacobianInverse(e_q);
    } else {
      Eigen::Map<Eigen::Matrix<double, 15, 3, Eigen::RowMajor>> J(jacobians[k]);
      J = sqrt_info_.middleCols<3>(row0);
    }
  }
  return true;
}

Vector15d ConsistencyFactor::residual(const StateBlocks& begin) const {
  Vector15d r;
  const double* params[5] = {begin.p, begin.q, begin.v, begin.ba, begin.bg};
  Evaluate(params, r.data(), nullptr);
  return r;
}

}  // namespace liwo
