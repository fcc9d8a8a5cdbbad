#include "liwo/core/point_to_plane.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "liwo/core/so3.hpp"

namespace liwo {

PlaneFit fitPlane(const Eigen::Vector3d* points, std::size_t n) {
  PlaneFit f;
  if (n < 3) return f;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) mean += points[i];
  mean /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d c = points[i] - mean;
    cov.noalias() += c * c.transpose();
  }
  cov /= static_cast<double>(n);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov);  // closed form for 3x3, ascending eigenvalues; much faster than the iterative solver
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);
  const double s1 = std::sqrt(ev(2)), s2 = std::sqrt(ev(1)), s3 = std::sqrt(ev(0));
  if (!(s1 > 1e-9)) return f;
  f.normal = es.eigenvectors().col(0).normalized();
  f.d = -f.normal.dot(mean);
  f.planarity = (s2 - s3) / s1;
  f.valid = std::isfinite(f.d) && f.normal.allFinite();
  return f;
}

PointToPlaneFactor::PointToPlaneFactor(const Eigen::Vector3d& point_imu, double alpha,
                                       const Eigen::Vector3d& normal, double d, double scale)
    : y_(point_imu), alpha_(alpha), n_(normal), d_(d), s_(scale) {}

double PointToPlaneFactor::distance(const double* p_b, const double* q_b, const double* p_e,
                                    const double* q_e) const {
  const Eigen::Map<const Eigen::Vector3d> tb(p_b), te(p_e);
  const Eigen::Map<const Eigen::Quaterniond> qb(q_b), qe(q_e);
  const Eigen::Vector3d phi = so3::logQ(qb.conjugate() * qe);
  const Eigen::Quaterniond qp = qb * so3::expQ(alpha_ * phi);
  const Eigen::Vector3d pw = qp * y_ + (1.0 - alpha_) * tb + alpha_ * te;
  return n_.dot(pw) + d_;
}

bool PointToPlaneFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> tb(parameters[0]), te(parameters[2]);
  const Eigen::Map<const Eigen::Quaterniond> qb(parameters[1]), qe(parameters[3]);
  const Eigen::Vector3d phi = so3::logQ(qb.conjugate() * qe);
  const Eigen::Vector3d aphi = alpha_ * phi;
  const Eigen::Quaterniond q_rel = so3::expQ(aphi);
  const Eigen::Matrix3d Rp = (qb * q_rel).toRotationMatrix();
  const Eigen::Vector3d pw = Rp * y_ + (1.0 - alpha_) * tb + alpha_ * te;
  residuals[0] = s_ * (n_.dot(pw) + d_);
  if (jacobians == nullptr) return true;

  // Row vector ∂r/∂θ_p for a right perturbation of the interpolated rotation.
  const Eigen::RowVector3d dr_dtheta = -s_ * n_.transpose() * Rp * so3::hat(y_);
  Eigen::Matrix3d dtheta_de = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d dtheta_db = Eigen::Matrix3d::Identity();
  if (alpha_ != 0.0) {
    const Eigen::Matrix3d A = alpha_ * so3::rightJacobian(aphi) * so3::rightJacobianInverse(phi);
    dtheta_de = A;
    dtheta_db = q_rel.toRotationMatrix().transpose() - A * so3::exp(phi).transpose();
  }
  if (jacobians[0] != nullptr) {
    Eigen::Map<Eigen::RowVector3d> J(jacobians[0]);
    J = s_ * (1.0 - alpha_) * n_.transpose();
  }
  if (jacobians[1] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 1, 4>> J(jacobians[1]);
    J.head<3>() = dr_dtheta * dtheta_db;
    J(3) = 0.0;
  }
  if (jacobians[2] != nullptr) {
    Eigen::Map<Eigen::RowVector3d> J(jacobians[2]);
    J = s_ * alpha_ * n_.transpose();
  }
  if (jacobians[3] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 1, 4>> J(jacobians[3]);
    J.head<3>() = dr_dtheta * dtheta_de;
    J(3) = 0.0;
  }
  return true;
}

}  // namespace liwo
