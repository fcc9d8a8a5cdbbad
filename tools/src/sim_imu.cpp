#include "liwo/tools/sim_imu.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace liwo::sim {

ImuSimulator::ImuSimulator(const ImuSimConfig& cfg, const Eigen::Vector3d& gravity_mps2, uint64_t seed)
    : cfg_(cfg), g_(gravity_mps2), rng_(seed, /*stream=*/1), bg_(cfg.gyro_bias0), ba_(cfg.acc_bias0) {
  if (cfg_.acc_vibration_rms_mps2 <= 0.0 && cfg_.gyro_vibration_rms_radps <= 0.0) return;
  // Tones at random frequencies in the band and random phases: rms of a sum of K tones = amplitude sqrt(K / 2).
  Rng vib(seed, /*stream=*/6);
  const double per_tone = std::sqrt(2.0 / kTones);
  const double axis_weight[3] = {0.6, 0.6, 1.0};  // the body shakes most vertically
  for (auto* tones : {&acc_tones_, &gyro_tones_}) {
    const double rms = tones == &acc_tones_ ? cfg_.acc_vibration_rms_mps2 : cfg_.gyro_vibration_rms_radps;
    for (int axis = 0; axis < 3; ++axis)
      for (int k = 0; k < kTones; ++k) {
        const double f =
            cfg_.vibration_band_lo_hz + (cfg_.vibration_band_hi_hz - cfg_.vibration_band_lo_hz) * vib.uniform();
        tones->push_back({2.0 * std::numbers::pi * f, 2.0 * std::numbers::pi * vib.uniform(),
                          rms * per_tone * axis_weight[axis]});
      }
  }
}

void ImuSimulator::vibration(double t_s, double speed_mps, Eigen::Vector3d& acc_mps2,
                             Eigen::Vector3d& gyro_radps) const {
  acc_mps2.setZero();
  gyro_radps.setZero();
  if (acc_tones_.empty()) return;
  const double scale = std::min(std::abs(speed_mps) / cfg_.vibration_ref_speed_mps, 1.5);
  if (scale == 0.0) return;  // standstill: the engine idles, the body does not shake
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 0; k < kTones; ++k) {
      const Tone& a = acc_tones_[axis * kTones + k];
      const Tone& g = gyro_tones_[axis * kTones + k];
      acc_mps2[axis] += scale * a.amplitude * std::sin(a.omega_radps * t_s + a.phase_rad);
      gyro_radps[axis] += scale * g.amplitude * std::sin(g.omega_radps * t_s + g.phase_rad);
    }
}

ImuSample ImuSimulator::measure(const TrajectorySample& s, int64_t t_ns) {
  const double dt = 1.0 / cfg_.rate_hz;
  if (cfg_.noise && !first_) {
    bg_ += cfg_.gyro_bias_random_walk * std::sqrt(dt) * gaussian3();
    ba_ += cfg_.acc_bias_random_walk * std::sqrt(dt) * gaussian3();
  }
  first_ = false;
  ImuSample m;
  m.t_ns = t_ns;
  m.gyro_radps = s.omega_body + bg_;
  m.acc_mps2 = s.R.transpose() * (s.a - g_) + ba_;
  if (!acc_tones_.empty()) {
    Eigen::Vector3d va, vg;
    vibration(s.t_s, s.speed_mps, va, vg);
    m.acc_mps2 += va;
    m.gyro_radps += vg;
  }
  if (cfg_.noise) {
    m.gyro_radps += cfg_.gyro_noise_density / std::sqrt(dt) * gaussian3();
    m.acc_mps2 += cfg_.acc_noise_density / std::sqrt(dt) * gaussian3();
  }
  return m;
}

}  // namespace liwo::sim
