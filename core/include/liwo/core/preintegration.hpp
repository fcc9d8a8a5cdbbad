#pragma once
// IMU-odometer preintegration between two sweep ends (paper Sec. IV-A-2, after Liu et al. and VINS-Mono).
// In the IMU frame o_b at t_begin, with biases (ba, bg) held at their linearisation point:
//   alpha: position increment from the accelerometer, beta: velocity increment, gamma: rotation increment,
//   eta:   displacement of the wheel-frame origin, from gyro-propagated rotation and wheel speed.
// Midpoint integration of each step [t_n, t_n+1]:
//   w   = (g_n + g_n+1)/2 - bg,                   R_n+1 = R_n Exp(w dt)
//   a   = (R_n (a_n - ba) + R_n+1 (a_n+1 - ba))/2, alpha += beta dt + a dt^2/2,  beta += a dt
//   eta += (R_n R_ok v_n + R_n+1 R_ok v_n+1) dt/2,  v = [wheel speed, 0, 0] in the wheel frame
// Error state (18, this order everywhere): [alpha 0-2, beta 3-5, theta 6-8, eta 9-11, ba 12-14, bg 15-17].
// Noise vector per step (24): [n_a0, n_g0, n_a1, n_g1, n_v0, n_v1, n_ba, n_bg]; docs/estimator-math.md.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <span>
#include <vector>

#include "liwo/core/noise.hpp"
#include "liwo/core/types.hpp"

namespace liwo {

using Matrix18d = Eigen::Matrix<double, 18, 18>;

namespace pre {
inline constexpr int kAlpha = 0, kBeta = 3, kTheta = 6, kEta = 9, kBa = 12, kBg = 15;
}

struct PreintegrationConfig {
  ImuWheelNoise noise;
  int64_t max_imu_gap_ns = 50'000'000;     // a step longer than this is counted in stats.imu_gaps
  int64_t max_wheel_gap_ns = 200'000'000;  // wheel data must cover the window without a longer hole
  bool compute_covariance = true;          // off for high-rate pose prediction
};

struct PreintegrationStats {
  int imu_steps = 0;               // integration steps (nodes - 1)
  int rejected_non_monotonic = 0;  // IMU or wheel samples not strictly after the previous accepted one
  int imu_gaps = 0;                // steps longer than max_imu_gap_ns
  int64_t longest_step_ns = 0;
  bool imu_extrapolated = false;  // the window starts before the first or ends after the last IMU sample
  bool has_wheel = false;         // wheel speed covered the window: eta is valid
  bool valid = false;             // at least one IMU sample and t_end > t_begin (or equal: identity)
};

// The integrated increments and everything the residual needs; copied into each ImuOdometerFactor.
struct PreintegratedDelta {
  double dt_s = 0.0;
  Eigen::Vector3d alpha = Eigen::Vector3d::Zero();
  Eigen::Vector3d beta = Eigen::Vector3d::Zero();
  Eigen::Quaterniond gamma = Eigen::Quaterniond::Identity();
  Eigen::Vector3d eta = Eigen::Vector3d::Zero();
  Eigen::Matrix3d J_alpha_ba = Eigen::Matrix3d::Zero(), J_alpha_bg = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d J_beta_ba = Eigen::Matrix3d::Zero(), J_beta_bg = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d J_gamma_bg = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d J_eta_bg = Eigen::Matrix3d::Zero();  // J_eta_ba is identically zero (eta never uses acc)
  Matrix18d covariance = Matrix18d::Zero();
  Eigen::Vector3d ba_lin = Eigen::Vector3d::Zero();  // biases the increments were integrated with
  Eigen::Vector3d bg_lin = Eigen::Vector3d::Zero();
  bool has_eta = false;

  // First-order bias correction (VINS-Mono): increments for biases (ba, bg) without re-integration.
  Eigen::Vector3d correctedAlpha(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) const;
  Eigen::Vector3d correctedBeta(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) const;
  Eigen::Quaterniond correctedGamma(const Eigen::Vector3d& bg) const;
  Eigen::Vector3d correctedEta(const Eigen::Vector3d& bg) const;
};

class Preintegration {
 public:
  // Integrates over [t_begin_ns, t_end_ns]. IMU (and wheel) samples may extend beyond the window: values at the
  // window ends are linearly interpolated (held if the data ends). Wheel speed is interpolated to IMU times.
  Preintegration(std::span<const ImuSample> imu, std::span<const WheelSample> wheel, int64_t t_begin_ns,
                 int64_t t_end_ns, const Eigen::Vector3d& ba, const Eigen::Vector3d& bg,
                 const Eigen::Isometry3d& T_imu_wheel, const PreintegrationConfig& config = {});
  // An empty, invalid preintegration (reset() makes it useful; for objects reused across sweeps).
  Preintegration();

  // The same as constructing anew, but reusing this object's buffers (no allocation once they are big enough).
  void reset(std::span<const ImuSample> imu, std::span<const WheelSample> wheel, int64_t t_begin_ns,
             int64_t t_end_ns, const Eigen::Vector3d& ba, const Eigen::Vector3d& bg,
             const Eigen::Isometry3d& T_imu_wheel, const PreintegrationConfig& config = {});

  // Integrate again from the stored samples with new biases (when first-order correction is not enough).
  void repropagate(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg);
  // Re-integrates if either bias moved more than its threshold from the linearisation point; true if it did.
  bool repropagateIfNeeded(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg, double ba_threshold,
                           double bg_threshold);

  const PreintegratedDelta& delta() const { return delta_; }
  const PreintegrationStats& stats() const { return stats_; }
  int64_t tBeginNs() const { return t_begin_ns_; }
  int64_t tEndNs() const { return t_end_ns_; }
  const Eigen::Isometry3d& T_imu_wheel() const { return T_imu_wheel_; }
  // Raw (biased) gyro at the window ends, for the wheel residuals' lever arm and yaw rate.
  const Eigen::Vector3d& gyroAtBegin() const { return nodes_.front().gyro; }
  const Eigen::Vector3d& gyroAtEnd() const { return nodes_.back().gyro; }
  // Wheel speed interpolated at t_end (0 without wheel coverage).
  double wheelSpeedAtEnd() const { return nodes_.back().speed_mps; }

 private:
  struct Node {
    int64_t t_ns;
    Eigen::Vector3d acc, gyro;
    double speed_mps;
  };
  std::vector<Node> nodes_;
  std::vector<ImuSample> imu_ok_;  // scratch of reset(): the accepted samples
  std::vector<WheelSample> wheel_ok_;
  int64_t t_begin_ns_ = 0, t_end_ns_ = 0;
  Eigen::Isometry3d T_imu_wheel_;
  PreintegrationConfig config_;
  PreintegrationStats stats_;
  PreintegratedDelta delta_;
};

}  // namespace liwo
