#include "liwo/core/point_to_plane.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <utility>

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
  f.thickness_m = s3;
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

PointToPlaneBatchFactor::PointToPlaneBatchFactor(std::vector<PointPlaneTerm> terms, double huber_m)
    : terms_(std::move(terms)), huber_m_(huber_m) {
  set_num_residuals(static_cast<int>(terms_.size()));
  *mutable_parameter_block_sizes() = {3, 4, 3, 4};
}

void PointToPlaneBatchFactor::clear() {
  terms_.clear();
  set_num_residuals(0);
}

void PointToPlaneBatchFactor::add(const PointPlaneTerm& t) {
  terms_.push_back(t);
  set_num_residuals(static_cast<int>(terms_.size()));
}

bool PointToPlaneBatchFactor::Evaluate(double const* const* parameters, double* residuals,
                                       double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> tb(parameters[0]), te(parameters[2]);
  const Eigen::Map<const Eigen::Quaterniond> qb(parameters[1]), qe(parameters[3]);
  // Shared by every point: the relative rotation and its inverse right Jacobian.
  const Eigen::Vector3d phi = so3::logQ(qb.conjugate() * qe);
  const bool want_jac = jacobians != nullptr;
  Eigen::Matrix3d jr_inv = Eigen::Matrix3d::Identity(), exp_phi_t = Eigen::Matrix3d::Identity();
  if (want_jac) {
    jr_inv = so3::rightJacobianInverse(phi);
    exp_phi_t = so3::exp(phi).transpose();
  }
  using Row3 = Eigen::Map<Eigen::RowVector3d>;
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    const PointPlaneTerm& t = terms_[i];
    const double a = t.alpha;
    const Eigen::Vector3d aphi = a * phi;
    const Eigen::Quaterniond q_rel = so3::expQ(aphi);
    const Eigen::Matrix3d Rp = (qb * q_rel).toRotationMatrix();
    const Eigen::Vector3d pw = Rp * t.point_imu + (1.0 - a) * tb + a * te;
    const double dist = t.normal.dot(pw) + t.d;
    double r = t.scale * dist;
    double jscale = 1.0;  // Huber: factor on the Jacobian row
    if (huber_m_ > 0.0 && std::abs(dist) > huber_m_) {
      const double delta = huber_m_ * t.scale;
      const double root = std::sqrt(2.0 * delta * std::abs(r) - delta * delta);
      jscale = delta / root;
      r = std::copysign(root, r);
    }
    residuals[i] = r;
    if (!want_jac) continue;
    const double s = jscale * t.scale;
    const Eigen::RowVector3d dr_dtheta = -s * t.normal.transpose() * Rp * so3::hat(t.point_imu);
    const Eigen::Matrix3d A = a * so3::rightJacobian(aphi) * jr_inv;
    if (jacobians[0] != nullptr) Row3(jacobians[0] + 3 * i) = s * (1.0 - a) * t.normal.transpose();
    if (jacobians[1] != nullptr) {
      Row3(jacobians[1] + 4 * i) = dr_dtheta * (q_rel.toRotationMatrix().transpose() - A * exp_phi_t);
      jacobians[1][4 * i + 3] = 0.0;
    }
    if (jacobians[2] != nullptr) Row3(jacobians[2] + 3 * i) = s * a * t.normal.transpose();
    if (jacobians[3] != nullptr) {
      Row3(jacobians[3] + 4 * i) = dr_dtheta * A;
      jacobians[3][4 * i + 3] = 0.0;
    }
  }
  return true;
}

}  // namespace liwo
