#pragma once
// Sensor noise of the IMU and the wheel encoder, and the whitening helper every inertial residual uses.
// Units: white-noise densities (per sqrt(Hz)) for signals integrated over time, plain sigmas for instantaneous
// observations. See docs/estimator-math.md ("Noise model") for how each enters the covariance.
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "liwo/core/types.hpp"

namespace liwo {

struct ImuWheelNoise {
  double acc_noise_density = 2.0e-2;            // accelerometer white noise, m/s^2/sqrt(Hz)
  double gyro_noise_density = 2.0e-3;           // gyroscope white noise, rad/s/sqrt(Hz)
  double acc_bias_rw = 1.0e-3;                  // accelerometer bias random walk, m/s^3/sqrt(Hz)
  double gyro_bias_rw = 1.0e-5;                 // gyroscope bias random walk, rad/s^2/sqrt(Hz)
  double wheel_speed_noise_density = 2.0e-2;    // forward wheel speed noise integrated into eta, m/s/sqrt(Hz)
  double wheel_lateral_noise_density = 5.0e-2;  // non-holonomic slip (wheel y, z) integrated into eta
  double wheel_speed_sigma_mps = 0.05;          // one wheel-velocity observation, forward axis (eq. 12)
  double wheel_lateral_sigma_mps = 0.1;         // one observation, lateral/vertical (non-holonomic) axes
  double wheel_yaw_rate_sigma_radps = 0.02;     // (v_r - v_l) / track vs gyro z
};

// Sigma of one wheel-speed observation: the configured sigma and the pulse rounding of the sample. Each side's
// speed is off by a difference of two roundings, uniform over one step each (variance step^2 / 6); the mean of
// the two sides halves that: step^2 / 12. A 96-pulse wheel at 50 Hz steps by ~1 m/s, so this dominates there;
// a 4096-pulse encoder at 100 Hz adds 0.014 m/s.
inline double wheelSpeedSigmaMps(const ImuWheelNoise& n, const WheelSample& w) {
  return std::sqrt(n.wheel_speed_sigma_mps * n.wheel_speed_sigma_mps + w.resolution_mps * w.resolution_mps / 12.0);
}
// Sigma of the wheel yaw rate (v_r - v_l) / track: both sides' rounding, 2 step^2 / 6, over track^2.
inline double wheelYawRateSigmaRadps(const ImuWheelNoise& n, const WheelSample& w, double track_width_m) {
  const double q =
      track_width_m > 0.0 ? w.resolution_mps * w.resolution_mps / (3.0 * track_width_m * track_width_m) : 0.0;
  return std::sqrt(n.wheel_yaw_rate_sigma_radps * n.wheel_yaw_rate_sigma_radps + q);
}

// Whitening matrix S with S^T S = cov^-1 (symmetric square root of the information). Eigenvalues below
// min_eig are clamped so that a near-singular covariance gives a large but finite weight, never NaN.
template <int N>
Eigen::Matrix<double, N, N> sqrtInformation(const Eigen::Matrix<double, N, N>& cov, double min_eig = 1e-12) {
  const Eigen::Matrix<double, N, N> sym = 0.5 * (cov + cov.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(sym);
  Eigen::Matrix<double, N, 1> inv_sqrt = es.eigenvalues();
  for (int i = 0; i < inv_sqrt.size(); ++i) inv_sqrt[i] = 1.0 / std::sqrt(std::max(inv_sqrt[i], min_eig));
  return es.eigenvectors() * inv_sqrt.asDiagonal() * es.eigenvectors().transpose();
}

inline Eigen::MatrixXd sqrtInformationDynamic(const Eigen::MatrixXd& cov, double min_eig = 1e-12) {
  const Eigen::MatrixXd sym = 0.5 * (cov + cov.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(sym);
  Eigen::VectorXd inv_sqrt = es.eigenvalues();
  for (int i = 0; i < inv_sqrt.size(); ++i) inv_sqrt[i] = 1.0 / std::sqrt(std::max(inv_sqrt[i], min_eig));
  return es.eigenvectors() * inv_sqrt.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace liwo
