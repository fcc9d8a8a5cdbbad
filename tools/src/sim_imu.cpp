#include "liwo/tools/sim_imu.hpp"

#include <cmath>

namespace liwo::sim {

ImuSimulator::ImuSimulator(const ImuSimConfig& cfg, const Eigen::Vector3d& gravity_mps2, uint64_t seed)
    : cfg_(cfg), g_(gravity_mps2), rng_(seed, /*stream=*/1), bg_(cfg.gyro_bias0), ba_(cfg.acc_bias0) {}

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
  if (cfg_.noise) {
    m.gyro_radps += cfg_.gyro_noise_density / std::sqrt(dt) * gaussian3();
    m.acc_mps2 += cfg_.acc_noise_density / std::sqrt(dt) * gaussian3();
  }
  return m;
}

}  // namespace liwo::sim
