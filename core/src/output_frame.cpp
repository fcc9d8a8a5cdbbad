#include "liwo/core/output_frame.hpp"

#include "liwo/core/so3.hpp"

namespace liwo {

std::string_view outputFrameName(OutputFrame f) {
  switch (f) {
    case OutputFrame::kVehicle:
      return "vehicle";
    case OutputFrame::kImu:
      return "imu";
    case OutputFrame::kLidar:
      return "lidar";
  }
  return "?";
}

std::optional<OutputFrame> parseOutputFrame(std::string_view name) {
  for (OutputFrame f : {OutputFrame::kVehicle, OutputFrame::kImu, OutputFrame::kLidar})
    if (name == outputFrameName(f)) return f;
  return std::nullopt;
}

std::string_view rosFrameId(OutputFrame f) {
  switch (f) {
    case OutputFrame::kVehicle:
      return "base_link";
    case OutputFrame::kImu:
      return "imu_link";
    case OutputFrame::kLidar:
      return "lidar_link";
  }
  return "?";
}

Eigen::Isometry3d imuToFrame(const Extrinsics& e, OutputFrame f) {
  switch (f) {
    case OutputFrame::kVehicle:
      return e.T_imu_vehicle.value_or(e.T_imu_wheel);
    case OutputFrame::kImu:
      return Eigen::Isometry3d::Identity();
    case OutputFrame::kLidar:
      return e.T_imu_lidar;
  }
  return Eigen::Isometry3d::Identity();
}

FrameState toFrame(const NavState& x, const Eigen::Vector3d& w_imu_radps, const Eigen::Isometry3d& T_imu_F) {
  const Eigen::Quaterniond q_wi = x.q.normalized();
  const Eigen::Matrix3d R_iF = T_imu_F.linear();
  const Eigen::Vector3d t_iF = T_imu_F.translation();
  FrameState s;
  s.t_ns = x.t_ns;
  s.p = x.p + q_wi * t_iF;
  s.q = (q_wi * Eigen::Quaterniond(R_iF)).normalized();
  const Eigen::Vector3d v_imu_body = q_wi.conjugate() * x.v + w_imu_radps.cross(t_iF);  // F's origin, IMU axes
  s.v_world_mps = q_wi * v_imu_body;
  s.v_body_mps = R_iF.transpose() * v_imu_body;
  s.w_body_radps = R_iF.transpose() * w_imu_radps;
  return s;
}

Eigen::Isometry3d imuPoseFromFrame(const Eigen::Isometry3d& T_w_F, const Eigen::Isometry3d& T_imu_F) {
  return T_w_F * T_imu_F.inverse();
}

Eigen::Matrix<double, 6, 6> poseCovarianceInFrame(const Eigen::Matrix<double, 6, 6>& cov_imu,
                                                  const Eigen::Quaterniond& q_w_imu,
                                                  const Eigen::Isometry3d& T_imu_F) {
  Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Zero();
  J.topLeftCorner<3, 3>().setIdentity();
  J.topRightCorner<3, 3>() = -q_w_imu.normalized().toRotationMatrix() * so3::hat(Eigen::Vector3d(T_imu_F.translation()));
  J.bottomRightCorner<3, 3>() = T_imu_F.linear().transpose();
  return J * cov_imu * J.transpose();
}

}  // namespace liwo
