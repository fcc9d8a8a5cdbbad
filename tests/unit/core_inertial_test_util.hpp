#pragma once
// Test helpers for the inertial/wheel residuals: numeric central-difference Jacobians of a Ceres cost function,
// with right perturbation q Exp(d) for 4-sized (quaternion) blocks, compared with the analytic ones.
#include <ceres/cost_function.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <vector>

#include "liwo/core/so3.hpp"

namespace liwo::test {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Returns the largest |analytic - numeric| / max(1, |analytic|_max) over all blocks; also EXPECTs the fourth
// column of every quaternion block to be zero.
inline double jacobianError(const ceres::CostFunction& f, std::vector<double*> params, double h = 1e-6) {
  const int nr = f.num_residuals();
  const std::vector<int32_t>& sizes = f.parameter_block_sizes();
  std::vector<RowMatrix> J(sizes.size());
  std::vector<double*> jac_ptrs(sizes.size());
  for (size_t k = 0; k < sizes.size(); ++k) {
    J[k] = RowMatrix::Constant(nr, sizes[k], 12345.0);  // poison: every entry must be written
    jac_ptrs[k] = J[k].data();
  }
  Eigen::VectorXd r0(nr);
  EXPECT_TRUE(f.Evaluate(params.data(), r0.data(), jac_ptrs.data()));
  double worst = 0.0;
  for (size_t k = 0; k < sizes.size(); ++k) {
    const bool is_quat = sizes[k] == 4;
    const int tangent = is_quat ? 3 : sizes[k];
    const std::vector<double> saved(params[k], params[k] + sizes[k]);
    RowMatrix Jn(nr, tangent);
    for (int i = 0; i < tangent; ++i) {
      Eigen::VectorXd rp(nr), rm(nr);
      for (int sgn : {+1, -1}) {
        if (is_quat) {
          Eigen::Vector3d d = Eigen::Vector3d::Zero();
          d[i] = sgn * h;
          const Eigen::Quaterniond q0(saved[3], saved[0], saved[1], saved[2]);
          const Eigen::Quaterniond q1 = q0 * so3::expQ(d);
          params[k][0] = q1.x(), params[k][1] = q1.y(), params[k][2] = q1.z(), params[k][3] = q1.w();
        } else {
          params[k][i] = saved[i] + sgn * h;
        }
        EXPECT_TRUE(f.Evaluate(params.data(), (sgn > 0 ? rp : rm).data(), nullptr));
        std::copy(saved.begin(), saved.end(), params[k]);
      }
      Jn.col(i) = (rp - rm) / (2.0 * h);
    }
    const RowMatrix Ja = J[k].leftCols(tangent);
    if (is_quat) {
      EXPECT_EQ(J[k].col(3).cwiseAbs().maxCoeff(), 0.0) << "block " << k << " 4th column";
    }
    const double scale = std::max(1.0, Ja.cwiseAbs().maxCoeff());
    const double err = (Ja - Jn).cwiseAbs().maxCoeff() / scale;
    EXPECT_LT(err, 1e-6) << "block " << k << "\nanalytic\n" << Ja << "\nnumeric\n" << Jn;
    worst = std::max(worst, err);
  }
  return worst;
}

}  // namespace liwo::test
