// Outputs in the vehicle / IMU / LiDAR frame: pose, twist and covariance moved rigidly, checked against numeric
// differences of the same rigid motion.
#include <gtest/gtest.h>

#include "liwo/core/output_frame.hpp"
#include "liwo/core/so3.hpp"

namespace liwo {
namespace {

Eigen::Isometry3d leverArm() {  // the IMU 1.7 m above the rear axle, 0.3 m ahead, mounted 1.3 deg off
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.0227, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(-0.3, 0.05, -1.7);
  return T;  // T_imu_vehicle
}

NavState someState() {
  NavState x;
  x.t_ns = 1'000'000'000;
  x.p = Eigen::Vector3d(3.0, -2.0, 0.5);
  x.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.1, 0.2, 1.0).normalized()));
  x.v = Eigen::Vector3d(8.0, 1.0, 0.2);
  return x;
}

TEST(OutputFrame, NamesParseAndFrames) {
  for (OutputFrame f : {OutputFrame::kVehicle, OutputFrame::kImu, OutputFrame::kLidar})
    EXPECT_EQ(parseOutputFrame(outputFrameName(f)), f);
  EXPECT_FALSE(parseOutputFrame("base_link"));
  EXPECT_EQ(rosFrameId(OutputFrame::kVehicle), "base_link");
  Extrinsics e;
  e.T_imu_wheel.translation() = Eigen::Vector3d(0, 0, -0.5);
  e.T_imu_lidar.translation() = Eigen::Vector3d(0.2, 0, 0.3);
  EXPECT_TRUE(imuToFrame(e, OutputFrame::kVehicle).isApprox(e.T_imu_wheel));  // unset: the wheel frame
  e.T_imu_vehicle = leverArm();
  EXPECT_TRUE(imuToFrame(e, OutputFrame::kVehicle).isApprox(leverArm()));
  EXPECT_TRUE(imuToFrame(e, OutputFrame::kLidar).isApprox(e.T_imu_lidar));
  EXPECT_TRUE(imuToFrame(e, OutputFrame::kImu).isApprox(Eigen::Isometry3d::Identity()));
}

TEST(OutputFrame, PoseAndTwistFollowTheRigidMotionOfTheFrame) {
  const NavState x = someState();
  const Eigen::Vector3d w(0.05, -0.02, 0.4);  // IMU frame
  const Eigen::Isometry3d T_iF = leverArm();
  const FrameState f = toFrame(x, w, T_iF);
  Eigen::Isometry3d T_wi = Eigen::Isometry3d::Identity();
  T_wi.linear() = x.q.toRotationMatrix();
  T_wi.translation() = x.p;
  const Eigen::Isometry3d T_wF = T_wi * T_iF;
  EXPECT_TRUE(f.p.isApprox(T_wF.translation(), 1e-12));
  EXPECT_TRUE(f.q.toRotationMatrix().isApprox(T_wF.linear(), 1e-12));
  EXPECT_TRUE(imuPoseFromFrame(T_wF, T_iF).isApprox(T_wi, 1e-12));
  // Move the IMU for dt with (v, w) and difference F's pose numerically.
  const double dt = 1e-6;
  NavState y = x;
  y.p = x.p + x.v * dt;
  y.q = x.q * so3::expQ(Eigen::Vector3d(w * dt));
  const FrameState g = toFrame(y, w, T_iF);
  const Eigen::Vector3d v_num = (g.p - f.p) / dt;
  EXPECT_LT((v_num - f.v_world_mps).norm(), 1e-5);
  EXPECT_LT((f.q.conjugate() * v_num - f.v_body_mps).norm(), 1e-5);
  const Eigen::Vector3d w_num = so3::logQ(f.q.conjugate() * g.q) / dt;
  EXPECT_LT((w_num - f.w_body_radps).norm(), 1e-6);
  // The lever arm matters: w x t_IF = (0.014, -0.035, -0.004) m/s between the IMU and the rear axle.
  EXPECT_NEAR((f.v_world_mps - x.v).norm(), w.cross(T_iF.translation()).norm(), 1e-12);
  EXPECT_GT((f.v_world_mps - x.v).norm(), 0.03);
}

TEST(OutputFrame, CovarianceMovesWithTheNumericJacobianOfTheFramePose) {
  const NavState x = someState();
  const Eigen::Isometry3d T_iF = leverArm();
  const FrameState f0 = toFrame(x, Eigen::Vector3d::Zero(), T_iF);
  Eigen::Matrix<double, 6, 6> J_num;
  const double h = 1e-7;
  for (int k = 0; k < 6; ++k) {
    NavState y = x;
    Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
    d(k) = h;
    y.p += d.head<3>();
    y.q = x.q * so3::expQ(Eigen::Vector3d(d.tail<3>()));
    const FrameState f = toFrame(y, Eigen::Vector3d::Zero(), T_iF);
    J_num.block<3, 1>(0, k) = (f.p - f0.p) / h;
    J_num.block<3, 1>(3, k) = so3::logQ(f0.q.conjugate() * f.q) / h;
  }
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Random();
  const Eigen::Matrix<double, 6, 6> cov = A * A.transpose() + Eigen::Matrix<double, 6, 6>::Identity();
  const Eigen::Matrix<double, 6, 6> expected = J_num * cov * J_num.transpose();
  const Eigen::Matrix<double, 6, 6> got = poseCovarianceInFrame(cov, x.q, T_iF);
  EXPECT_LT((got - expected).cwiseAbs().maxCoeff(), 1e-5 * expected.cwiseAbs().maxCoeff());
  // The identity frame leaves it alone.
  EXPECT_TRUE(poseCovarianceInFrame(cov, x.q, Eigen::Isometry3d::Identity()).isApprox(cov));
}

}  // namespace
}  // namespace liwo
