#pragma once
// SO(3) helpers shared by the residuals: hat, Exp, Log and the right Jacobian (Sola, "A micro Lie theory",
// eqs. 143-146). All perturbations in liwo are on the right: R ⊕ δ = R Exp(δ).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>

namespace liwo::so3 {

template <typename T>
Eigen::Matrix<T, 3, 3> hat(const Eigen::Matrix<T, 3, 1>& w) {
  Eigen::Matrix<T, 3, 3> m;
  m << T(0), -w.z(), w.y(), w.z(), T(0), -w.x(), -w.y(), w.x(), T(0);
  return m;
}

// Exp as a unit quaternion; second-order series near zero so that small angles keep full precision.
inline Eigen::Quaterniond expQ(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  if (theta2 < 1e-16) {
    Eigen::Quaterniond q(1.0, 0.5 * w.x(), 0.5 * w.y(), 0.5 * w.z());
    return q.normalized();
  }
  const double theta = std::sqrt(theta2);
  const double s = std::sin(0.5 * theta) / theta;
  return {std::cos(0.5 * theta), s * w.x(), s * w.y(), s * w.z()};
}

inline Eigen::Matrix3d exp(const Eigen::Vector3d& w) { return expQ(w).toRotationMatrix(); }

// Log of a unit quaternion, angle in [0, pi].
inline Eigen::Vector3d logQ(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in;
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double sin_half = v.norm();
  if (sin_half < 1e-10) return 2.0 * v / q.w();
  const double theta = 2.0 * std::atan2(sin_half, q.w());
  return theta / sin_half * v;
}

inline Eigen::Vector3d log(const Eigen::Matrix3d& R) { return logQ(Eigen::Quaterniond(R)); }

// Right Jacobian Jr(w): Exp(w + δ) ≈ Exp(w) Exp(Jr(w) δ).
inline Eigen::Matrix3d rightJacobian(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  if (theta2 < 1e-10) return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 6.0;
  const double theta = std::sqrt(theta2);
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(theta)) / theta2 * W +
         (theta - std::sin(theta)) / (theta2 * theta) * W * W;
}

// Inverse right Jacobian: Log(Exp(w) Exp(δ)) ≈ w + Jr^-1(w) δ.
inline Eigen::Matrix3d rightJacobianInverse(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  if (theta2 < 1e-10) return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 12.0;
  const double theta = std::sqrt(theta2);
  return Eigen::Matrix3d::Identity() + 0.5 * W +
         (1.0 / theta2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta))) * W * W;
}

}  // namespace liwo::so3
