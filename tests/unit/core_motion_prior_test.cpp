// Lidar mode's constant-velocity prior: zero at the predicted motion, analytic Jacobians against central
// differences (right perturbation of both quaternions).
#include <gtest/gtest.h>

#include "core_inertial_test_util.hpp"
#include "liwo/core/motion_prior_factor.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

TEST(CoreMotionPrior, ZeroAtThePredictedMotionAndJacobiansMatchNumeric) {
  const Eigen::Vector3d dp(0.8, -0.05, 0.02);
  const Eigen::Quaterniond dq = so3::expQ(Eigen::Vector3d(0.001, -0.002, 0.03));
  const MotionPriorFactor f(dp, dq, 0.5, 0.05);
  const Eigen::Quaterniond qb = so3::expQ(Eigen::Vector3d(0.1, -0.2, 0.7));
  const Eigen::Vector3d pb(3.0, -1.0, 0.5);
  Eigen::Vector3d pe = pb + qb * dp;
  Eigen::Quaterniond qe = qb * dq;
  double p_b[3] = {pb.x(), pb.y(), pb.z()}, q_b[4] = {qb.x(), qb.y(), qb.z(), qb.w()};
  double p_e[3] = {pe.x(), pe.y(), pe.z()}, q_e[4] = {qe.x(), qe.y(), qe.z(), qe.w()};
  const double* params[4] = {p_b, q_b, p_e, q_e};
  Eigen::Matrix<double, 6, 1> r;
  ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-12);
  // Away from the prediction, where the Jacobians are not trivial.
  pe += Eigen::Vector3d(0.3, 0.2, -0.1);
  qe = qe * so3::expQ(Eigen::Vector3d(0.05, 0.02, -0.1));
  p_e[0] = pe.x(), p_e[1] = pe.y(), p_e[2] = pe.z();
  q_e[0] = qe.x(), q_e[1] = qe.y(), q_e[2] = qe.z(), q_e[3] = qe.w();
  ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
  EXPECT_GT(r.norm(), 0.5);
  EXPECT_LT(test::jacobianError(f, {p_b, q_b, p_e, q_e}), 1e-6);
}

}  // namespace
}  // namespace liwo
