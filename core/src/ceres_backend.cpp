#include "ceres_backend.hpp"

#include <Eigen/Cholesky>

namespace liwo {

Eigen::Matrix<double, 6, 6> ceresEndCovariance(ceres::Problem& problem, StateBlocks& b, StateBlocks& e,
                                               const Eigen::Matrix<double, 6, 6>& fallback) {
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = {b.p, b.q, e.p, e.q};  // end pose at tangent columns 6..11
  for (double* blk : {b.v, b.ba, b.bg, e.v, e.ba, e.bg})
    if (problem.HasParameterBlock(blk) && !problem.IsParameterBlockConstant(blk))
      eo.parameter_blocks.push_back(blk);
  ceres::CRSMatrix J;
  if (!problem.Evaluate(eo, nullptr, nullptr, nullptr, &J) || J.num_cols < 12) return fallback;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(J.num_cols, J.num_cols);
  for (int r = 0; r < J.num_rows; ++r) {
    for (int i = J.rows[r]; i < J.rows[r + 1]; ++i)
      for (int k = J.rows[r]; k < J.rows[r + 1]; ++k) H(J.cols[i], J.cols[k]) += J.values[i] * J.values[k];
  }
  const Eigen::MatrixXd P = H.ldlt().solve(Eigen::MatrixXd::Identity(J.num_cols, J.num_cols));
  return P.allFinite() ? Eigen::Matrix<double, 6, 6>(P.block<6, 6>(6, 6)) : fallback;
}

}  // namespace liwo
