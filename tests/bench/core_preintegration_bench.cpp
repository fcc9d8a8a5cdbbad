// Preintegration cost per IMU sample: a 10 Hz sweep of 400 Hz IMU with 100 Hz wheel, with and without the
// 18x18 covariance propagation, and the IMU-odometer residual evaluation with Jacobians.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "liwo/core/imu_odometer_factor.hpp"
#include "liwo/core/manifold.hpp"
#include "liwo/core/preintegration.hpp"

namespace liwo {
namespace {

struct Data {
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  Eigen::Isometry3d T_ok = Eigen::Isometry3d::Identity();
  Data() {
    T_ok.translation() = Eigen::Vector3d(-0.8, 0.1, -0.4);
    for (int64_t t = 0; t <= 120'000'000; t += 2'500'000) {
      const double s = 1e-9 * static_cast<double>(t);
      imu.push_back(
          {t, Eigen::Vector3d(0.01 * std::sin(s), 0.02, 0.3), Eigen::Vector3d(0.5 * std::cos(s), 1.5, 9.81)});
    }
    for (int64_t t = 0; t <= 120'000'000; t += 10'000'000) wheel.push_back({t, 4.9, 5.1});
  }
};

void preintegrate(benchmark::State& state, bool covariance) {
  const Data d;
  PreintegrationConfig cfg;
  cfg.compute_covariance = covariance;
  int64_t steps = 0;
  for (auto _ : state) {
    const Preintegration p(d.imu, d.wheel, 5'000'000, 105'000'000, Eigen::Vector3d::Zero(),
                           Eigen::Vector3d::Zero(), d.T_ok, cfg);
    benchmark::DoNotOptimize(p.delta().alpha);
    steps += p.stats().imu_steps;
  }
  state.SetItemsProcessed(steps);  // items/s = IMU samples/s; ns per sample = 1e9 / that
}

void BM_PreintegrationWithCovariance(benchmark::State& state) {
  preintegrate(state, true);
}
void BM_PreintegrationNoCovariance(benchmark::State& state) {
  preintegrate(state, false);
}
BENCHMARK(BM_PreintegrationWithCovariance);
BENCHMARK(BM_PreintegrationNoCovariance);

void BM_ImuOdometerFactorEvaluate(benchmark::State& state) {
  const Data d;
  const Preintegration p(d.imu, d.wheel, 5'000'000, 105'000'000, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                         d.T_ok);
  const ImuOdometerFactor f(p.delta(), Eigen::Vector3d(0, 0, -9.81), d.T_ok.translation(), true);
  StateBlocks b, e;
  e.p[0] = 0.5;
  e.v[0] = 5.0;
  const double* params[10] = {b.p, b.q, b.v, b.ba, b.bg, e.p, e.q, e.v, e.ba, e.bg};
  std::vector<std::vector<double>> jac_store;
  std::vector<double*> jac;
  for (int size : f.parameter_block_sizes()) {
    jac_store.emplace_back(18 * size);
    jac.push_back(jac_store.back().data());
  }
  double r[18];
  for (auto _ : state) {
    f.Evaluate(params, r, jac.data());
    benchmark::DoNotOptimize(r[0]);
  }
}
BENCHMARK(BM_ImuOdometerFactorEvaluate);

}  // namespace
}  // namespace liwo
