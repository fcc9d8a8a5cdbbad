#pragma once
// Simulated IMU: the trajectory's body rate and specific force f = R^T (a - g), plus white noise and a bias
// random walk (continuous-time densities, discretised at the sample rate as in Kalibr's noise model).
#include <cstdint>
#include <vector>

#include "liwo/core/types.hpp"
#include "liwo/tools/sim_random.hpp"
#include "liwo/tools/sim_trajectory.hpp"

namespace liwo::sim {

struct ImuSimConfig {
  double rate_hz = 200.0;
  double gyro_noise_density = 1.7e-4;                    // rad/s/sqrt(Hz)
  double acc_noise_density = 2.0e-3;                     // m/s^2/sqrt(Hz)
  double gyro_bias_random_walk = 2.0e-5;                 // rad/s^2/sqrt(Hz)
  double acc_bias_random_walk = 3.0e-4;                  // m/s^3/sqrt(Hz)
  Eigen::Vector3d gyro_bias0 = Eigen::Vector3d::Zero();  // initial biases (rad/s, m/s^2)
  Eigen::Vector3d acc_bias0 = Eigen::Vector3d::Zero();
  bool noise = true;  // false: exact measurements (biases still added)
  // Road and engine vibration (hard world): per axis a sum of sinusoids in the band, rms scaled by
  // speed / vibration_ref_speed_mps (at most 1.5x), zero at standstill. Not in the ground truth (sub-mm).
  double acc_vibration_rms_mps2 = 0.0;
  double gyro_vibration_rms_radps = 0.0;
  double vibration_band_lo_hz = 10.0, vibration_band_hi_hz = 30.0;
  double vibration_ref_speed_mps = 8.0;
};

class ImuSimulator {
 public:
  ImuSimulator(const ImuSimConfig& cfg, const Eigen::Vector3d& gravity_mps2, uint64_t seed);

  // One measurement at the trajectory sample; advances the biases by one sample period first.
  ImuSample measure(const TrajectorySample& s, int64_t t_ns);

  // The vibration added at a time and speed (acc, gyro), for tests.
  void vibration(double t_s, double speed_mps, Eigen::Vector3d& acc_mps2, Eigen::Vector3d& gyro_radps) const;

  const Eigen::Vector3d& gyroBias() const { return bg_; }
  const Eigen::Vector3d& accBias() const { return ba_; }

 private:
  Eigen::Vector3d gaussian3() { return {rng_.gaussian(), rng_.gaussian(), rng_.gaussian()}; }

  ImuSimConfig cfg_;
  Eigen::Vector3d g_;
  Rng rng_;
  Eigen::Vector3d bg_, ba_;
  bool first_ = true;
  struct Tone {
    double omega_radps, phase_rad, amplitude;
  };
  static constexpr int kTones = 5;            // per axis
  std::vector<Tone> acc_tones_, gyro_tones_;  // 3 x kTones each, axis-major
};

}  // namespace liwo::sim
