// Costs of the simulator's parts: one LiDAR packet (all its rays), one ray cast per scene, one trajectory
// sample. liwo-sim's speed per simulated second follows: packets/s x packet cost + IMU/wheel/GT samples.
#include <benchmark/benchmark.h>

#include <cmath>

#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_lidar.hpp"
#include "liwo/tools/sim_random.hpp"

namespace liwo::sim {
namespace {

void BM_RayCast(benchmark::State& state, const char* scene_name) {
  const SimConfig cfg = loadScene(scene_name);
  Scene scene(cfg.geometry);
  Rng rng(1);
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> rays(4096);
  for (auto& [o, d] : rays) {
    const double x = cfg.trajectory.start_xy.x() + 40 * (rng.uniform() - 0.5);
    const double y = cfg.trajectory.start_xy.y() + 40 * (rng.uniform() - 0.5);
    o = Eigen::Vector3d(x, y, cfg.geometry.ground.height(x, y) + 1.8);
    const double az = 2 * M_PI * rng.uniform(), el = (rng.uniform() * 26.0 - 15.0) * M_PI / 180.0;
    d = Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  }
  size_t i = 0;
  for (auto _ : state) {
    const auto& [o, d] = rays[i++ & 4095];
    benchmark::DoNotOptimize(scene.cast(o, d, 0.0, 100.0));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK_CAPTURE(BM_RayCast, urban_loop, "urban_loop");
BENCHMARK_CAPTURE(BM_RayCast, parking_lot, "parking_lot");
BENCHMARK_CAPTURE(BM_RayCast, corridor, "corridor");
BENCHMARK_CAPTURE(BM_RayCast, hills, "hills");

void BM_LidarPacket(benchmark::State& state, const char* scene_name) {
  const SimConfig cfg = loadScene(scene_name);
  Scene scene(cfg.geometry);
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 600.0);
  LidarSimulator lidar(cfg.lidar, scene, traj, 1);
  for (int k = 0; k < 20000; ++k) lidar.nextPacket();  // skip the standstill: drive at speed
  for (auto _ : state) benchmark::DoNotOptimize(lidar.nextPacket().sequences.size());
  // Simulated seconds per wall second = 1 / (packets per s x time per packet).
  state.counters["packets_per_sim_s"] = 1e9 / static_cast<double>(lidar.packetPeriodNs());
}
BENCHMARK_CAPTURE(BM_LidarPacket, urban_loop_vlp16, "urban_loop")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LidarPacket, parking_lot_vlp16_dual, "parking_lot")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LidarPacket, corridor_vlp16, "corridor")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LidarPacket, hills_hdl32e, "hills")->Unit(benchmark::kMicrosecond);

void BM_TrajectorySample(benchmark::State& state) {
  const SimConfig cfg = loadScene("hills");
  const Trajectory traj(cfg.trajectory, cfg.geometry.ground, 600.0);
  double t = 10.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(traj.sample(t));
    t += 0.005;
    if (t > 590) t = 10.0;
  }
}
BENCHMARK(BM_TrajectorySample);

}  // namespace
}  // namespace liwo::sim
