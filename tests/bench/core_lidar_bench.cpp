// LiDAR pipeline timings: stages (down-sampling, neighbour search, hashing) and whole sweeps on real KITTI scans
// and on a synthetic ~30k-point 32-beam sweep. Sweep benchmarks report p50/p99 of per-sweep wall and thread-CPU
// time (the CPU time is what one core costs, independent of other load on the machine).
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <unordered_map>

#include "liwo/core/estimator.hpp"
#include "liwo/core/preprocessing.hpp"
#include "liwo/core/so3.hpp"
#include "liwo/core/voxel_map.hpp"
#include "liwo/tools/kitti.hpp"
#include "liwo/tools/recording_reader.hpp"

namespace {
using namespace liwo;

std::filesystem::path kittiDir() {
  const char* env = std::getenv("LIWO_SHARED_DATA_DIR");
  return std::filesystem::path(env != nullptr && *env != '\0' ? env : LIWO_SHARED_DATA_DIR) / "kitti00";
}

const std::vector<Sweep>& kittiSweeps() {
  static const std::vector<Sweep> sweeps = [] {
    std::vector<Sweep> v;
    if (!tools::isKittiSequence(kittiDir())) return v;
    const tools::KittiSequence seq = tools::openKitti(kittiDir());
    for (std::size_t k = 0; k < seq.scans.size(); ++k)
      v.push_back(tools::readKittiScan(seq.scans[k], seq.t_ns[k], k));
    return v;
  }();
  return sweeps;
}

double castRay(const Eigen::Vector3d& p, const Eigen::Vector3d& d) {
  const Eigen::Vector3d lo(-30, -20, -1.8), hi(40, 25, 8);
  double t = 1e9;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) continue;
    const double ta = ((d[a] > 0 ? hi[a] : lo[a]) - p[a]) / d[a];
    if (ta > 0) t = std::min(t, ta);
  }
  // A grid of pillars gives structure in every direction.
  for (int i = -2; i <= 3; ++i) {
    for (int j = -1; j <= 2; ++j) {
      const Eigen::Vector2d c(10.0 * i + 3, 9.0 * j - 2);
      const Eigen::Vector2d o = p.head<2>() - c, dd = d.head<2>();
      const double A = dd.squaredNorm(), B = 2 * o.dot(dd), C = o.squaredNorm() - 0.4 * 0.4;
      const double disc = B * B - 4 * A * C;
      if (A < 1e-12 || disc < 0) continue;
      const double tc = (-B - std::sqrt(disc)) / (2 * A);
      if (tc > 0) t = std::min(t, tc);
    }
  }
  return t;
}

// 32 beams x 1000 azimuths, sensor moving at 10 m/s and yawing at 0.3 rad/s, per-point times.
Sweep syntheticSweep(uint64_t seq) {
  Sweep s;
  s.seq = seq;
  const double t0 = 0.1 * static_cast<double>(seq);
  s.t_begin_ns = static_cast<int64_t>(std::llround(t0 * 1e9));
  s.t_end_ns = s.t_begin_ns + 100'000'000;
  for (int i = 0; i < 1000; ++i) {
    const double frac = (i + 0.5) / 1000.0, t = t0 + 0.1 * frac;
    const Eigen::Matrix3d R = so3::exp(Eigen::Vector3d(0, 0, 0.3 * t));
    const Eigen::Vector3d pos(10.0 * t - 15.0, 0.5 * t, 0.0);
    const double az = 2 * M_PI * frac;
    for (int b = 0; b < 32; ++b) {
      const double el = (-25.0 + 40.0 * b / 31.0) * M_PI / 180.0;
      const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Eigen::Vector3d x = castRay(pos, R * d) * d;
      Point p;
      p.x = static_cast<float>(x.x());
      p.y = static_cast<float>(x.y());
      p.z = static_cast<float>(x.z());
      p.t_ns = s.t_begin_ns + static_cast<int64_t>(std::llround(1e8 * frac));
      s.points.push_back(p);
    }
  }
  return s;
}

int64_t threadCpuNs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

// Solver backend of every benchmark: LIWO_BENCH_BACKEND=ceres|lm (default: EstimatorConfig's).
EstimatorConfig benchConfig() {
  EstimatorConfig cfg;
  const char* b = std::getenv("LIWO_BENCH_BACKEND");
  if (b != nullptr && *b != '\0') cfg.solver.backend = parseSolverBackend(b).value_or(cfg.solver.backend);
  return cfg;
}

// A recording (liwo-sim or liwo-record) replayed into the estimator as liwo-run does: IMU and wheel samples up to
// each sweep's end (plus one) before the sweep. Chosen by LIWO_BENCH_RECORDING (skipped when unset), mode by
// LIWO_BENCH_MODE (default liwo), at most LIWO_BENCH_SWEEPS sweeps (default 200) kept in memory.
struct RecordingStep {
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  Sweep sweep;
};
struct RecordingData {
  Extrinsics extrinsics;
  Mode mode = Mode::kLiwo;
  std::vector<RecordingStep> steps;
};

const RecordingData& recordingData() {
  static const RecordingData data = [] {
    RecordingData d;
    const char* dir = std::getenv("LIWO_BENCH_RECORDING");
    if (dir == nullptr || *dir == '\0') return d;
    const char* mode = std::getenv("LIWO_BENCH_MODE");
    if (mode != nullptr && *mode != '\0') d.mode = parseMode(mode).value_or(Mode::kLiwo);
    const char* n = std::getenv("LIWO_BENCH_SWEEPS");
    const std::size_t max_sweeps = n != nullptr && *n != '\0' ? std::stoul(n) : 200;
    RecordingReader rec(dir);
    d.extrinsics = recordingExtrinsics(rec.manifest());
    const auto& imu = rec.imu();
    const auto& wheel = rec.wheel();
    std::size_t next_imu = 0, next_wheel = 0;
    RecordingStep st;
    while (d.steps.size() < max_sweeps && rec.nextSweep(st.sweep)) {
      st.imu.clear();
      st.wheel.clear();
      while (next_imu < imu.size() && (next_imu == 0 || imu[next_imu - 1].t_ns <= st.sweep.t_end_ns))
        st.imu.push_back(imu[next_imu++]);
      while (next_wheel < wheel.size() && (next_wheel == 0 || wheel[next_wheel - 1].t_ns <= st.sweep.t_end_ns))
        st.wheel.push_back(wheel[next_wheel++]);
      d.steps.push_back(st);
    }
    return d;
  }();
  return data;
}

// Whole sweeps through a warm estimator; restarts (untimed) after the last sweep of the sequence.
void runSweeps(benchmark::State& state, const std::vector<Sweep>& sweeps) {
  if (sweeps.size() < 3) {
    state.SkipWithError("no data");
    return;
  }
  std::unique_ptr<Estimator> est;
  std::size_t next = sweeps.size();
  std::vector<double> wall_ms, cpu_ms, pre_ms, assoc_ms, solve_ms, map_ms, outer;
  std::size_t points = 0;
  for (auto _ : state) {
    if (next >= sweeps.size()) {
      state.PauseTiming();
      est = std::make_unique<Estimator>(benchConfig(), threadCpuNs);
      est->processSweep(sweeps[0]);
      next = 1;
      state.ResumeTiming();
    }
    const auto w0 = std::chrono::steady_clock::now();
    const int64_t c0 = threadCpuNs();
    const SweepResult r = est->processSweep(sweeps[next]);
    cpu_ms.push_back(1e-6 * static_cast<double>(threadCpuNs() - c0));
    wall_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count());
    points += sweeps[next].points.size();
    pre_ms.push_back(1e-6 * static_cast<double>(r.report.preprocess_ns));
    assoc_ms.push_back(1e-6 * static_cast<double>(r.report.associate_ns));
    solve_ms.push_back(1e-6 * static_cast<double>(r.report.solve_ns));
    map_ms.push_back(1e-6 * static_cast<double>(r.report.map_update_ns));
    outer.push_back(r.report.outer_iterations);
    benchmark::DoNotOptimize(r.state.end.p);
    ++next;
  }
  state.counters["wall_p50_ms"] = percentile(wall_ms, 0.5);
  state.counters["wall_p99_ms"] = percentile(wall_ms, 0.99);
  state.counters["cpu_p50_ms"] = percentile(cpu_ms, 0.5);
  state.counters["cpu_p99_ms"] = percentile(cpu_ms, 0.99);
  // Stage medians, thread-CPU time (the estimator's injected clock is the thread CPU clock here).
  state.counters["pre_p50_ms"] = percentile(pre_ms, 0.5);
  state.counters["assoc_p50_ms"] = percentile(assoc_ms, 0.5);
  state.counters["solve_p50_ms"] = percentile(solve_ms, 0.5);
  state.counters["map_p50_ms"] = percentile(map_ms, 0.5);
  state.counters["outer_p50"] = percentile(outer, 0.5);
  state.counters["points_per_sweep"] = static_cast<double>(points) / static_cast<double>(wall_ms.size());
}

// Every sweep of the recording once per benchmark run (IMU/wheel feeding untimed), stages in thread-CPU time.
void BM_SweepRecording(benchmark::State& state) {
  const RecordingData& d = recordingData();
  if (d.steps.size() < 3) return state.SkipWithError("set LIWO_BENCH_RECORDING to a recording folder");
  EstimatorConfig cfg = benchConfig();
  cfg.mode = d.mode;
  cfg.extrinsics = d.extrinsics;
  std::vector<double> cpu_ms, pre_ms, assoc_ms, solve_ms, map_ms, outer;
  std::size_t points = 0;
  for (auto _ : state) {
    Estimator est(cfg, threadCpuNs);
    for (const RecordingStep& st : d.steps) {
      for (const ImuSample& s : st.imu) est.addImu(s);
      for (const WheelSample& s : st.wheel) est.addWheel(s);
      const int64_t c0 = threadCpuNs();
      const SweepResult r = est.processSweep(st.sweep);
      const int64_t c1 = threadCpuNs();
      benchmark::DoNotOptimize(r.state.end.p);
      if (!r.accepted || r.report.outer_iterations == 0) continue;  // waiting for init, or the first sweep
      cpu_ms.push_back(1e-6 * static_cast<double>(c1 - c0));
      points += st.sweep.points.size();
      pre_ms.push_back(1e-6 * static_cast<double>(r.report.preprocess_ns));
      assoc_ms.push_back(1e-6 * static_cast<double>(r.report.associate_ns));
      solve_ms.push_back(1e-6 * static_cast<double>(r.report.solve_ns));
      map_ms.push_back(1e-6 * static_cast<double>(r.report.map_update_ns));
      outer.push_back(r.report.outer_iterations);
    }
  }
  if (cpu_ms.empty()) return state.SkipWithError("no sweep estimated");
  state.counters["cpu_p50_ms"] = percentile(cpu_ms, 0.5);
  state.counters["cpu_p99_ms"] = percentile(cpu_ms, 0.99);
  state.counters["cpu_max_ms"] = *std::max_element(cpu_ms.begin(), cpu_ms.end());
  state.counters["pre_p50_ms"] = percentile(pre_ms, 0.5);
  state.counters["assoc_p50_ms"] = percentile(assoc_ms, 0.5);
  state.counters["solve_p50_ms"] = percentile(solve_ms, 0.5);
  state.counters["map_p50_ms"] = percentile(map_ms, 0.5);
  state.counters["outer_p50"] = percentile(outer, 0.5);
  state.counters["points_per_sweep"] = static_cast<double>(points) / static_cast<double>(cpu_ms.size());
}
BENCHMARK(BM_SweepRecording)->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_SweepKitti(benchmark::State& state) {
  runSweeps(state, kittiSweeps());
}
BENCHMARK(BM_SweepKitti)->Unit(benchmark::kMillisecond)->Iterations(38);

void BM_SweepSynthetic32Beam(benchmark::State& state) {
  static const std::vector<Sweep> sweeps = [] {
    std::vector<Sweep> v;
    for (uint64_t k = 0; k < 20; ++k) v.push_back(syntheticSweep(k));
    return v;
  }();
  runSweeps(state, sweeps);
}
BENCHMARK(BM_SweepSynthetic32Beam)->Unit(benchmark::kMillisecond)->Iterations(38);

void BM_DownsampleKitti(benchmark::State& state) {
  if (kittiSweeps().empty()) return state.SkipWithError("no data");
  const PreprocessConfig cfg;
  for (auto _ : state) {
    auto d = downsampleSweep(kittiSweeps()[0], cfg, nullptr);
    benchmark::DoNotOptimize(d.data());
  }
}
BENCHMARK(BM_DownsampleKitti)->Unit(benchmark::kMillisecond);

void BM_VoxelMapNearest20(benchmark::State& state) {
  if (kittiSweeps().size() < 2) return state.SkipWithError("no data");
  VoxelMap map;
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : downsampleSweep(kittiSweeps()[0], PreprocessConfig{}, nullptr)) pts.push_back(p.xyz());
  map.addPoints(pts);
  std::vector<Eigen::Vector3d> queries;
  for (const auto& p : gridSubsample(downsampleSweep(kittiSweeps()[1], PreprocessConfig{}, nullptr), 1.5, 2500))
    queries.push_back(p.xyz());
  std::vector<Eigen::Vector3d> out;
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(map.nearest(queries[i], 20, &out));
    i = (i + 1) % queries.size();
  }
}
BENCHMARK(BM_VoxelMapNearest20);

// Hash table choice for the map: 27 lookups per query dominate; compare std::unordered_map with the splitmix hash
// (the one used), with libstdc++'s identity hash, and a linear-probing open-addressing table.
std::vector<uint64_t> keysOfKitti(VoxelMap& map) {
  std::vector<uint64_t> keys;
  for (const auto& p : downsampleSweep(kittiSweeps()[0], PreprocessConfig{}, nullptr))
    keys.push_back(map.keyOf(p.xyz()));
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

template <typename Hash>
void BM_HashLookup(benchmark::State& state) {
  if (kittiSweeps().empty()) return state.SkipWithError("no data");
  VoxelMap m;
  const std::vector<uint64_t> keys = keysOfKitti(m);
  std::unordered_map<uint64_t, int, Hash> table;
  for (uint64_t k : keys) table[k] = 1;
  std::mt19937_64 rng(1);
  std::vector<uint64_t> probes;  // half hits, half neighbouring misses, like the 27-voxel scan
  for (int i = 0; i < 4096; ++i) probes.push_back(keys[rng() % keys.size()] + (i % 2));
  std::size_t i = 0, hits = 0;
  for (auto _ : state) {
    hits += table.count(probes[i]);
    i = (i + 1) & 4095;
  }
  benchmark::DoNotOptimize(hits);
}
BENCHMARK_TEMPLATE(BM_HashLookup, VoxelKeyHash);
BENCHMARK_TEMPLATE(BM_HashLookup, std::hash<uint64_t>);

void BM_HashLookupOpenAddressing(benchmark::State& state) {
  if (kittiSweeps().empty()) return state.SkipWithError("no data");
  VoxelMap m;
  const std::vector<uint64_t> keys = keysOfKitti(m);
  std::size_t cap = 1;
  while (cap < 2 * keys.size()) cap <<= 1;
  constexpr uint64_t kEmpty = ~uint64_t{0};
  std::vector<uint64_t> slots(cap, kEmpty);
  const VoxelKeyHash h;
  for (uint64_t k : keys) {
    std::size_t s = h(k) & (cap - 1);
    while (slots[s] != kEmpty) s = (s + 1) & (cap - 1);
    slots[s] = k;
  }
  std::mt19937_64 rng(1);
  std::vector<uint64_t> probes;
  for (int i = 0; i < 4096; ++i) probes.push_back(keys[rng() % keys.size()] + (i % 2));
  std::size_t i = 0, hits = 0;
  for (auto _ : state) {
    const uint64_t k = probes[i];
    std::size_t s = h(k) & (cap - 1);
    while (slots[s] != kEmpty && slots[s] != k) s = (s + 1) & (cap - 1);
    hits += slots[s] == k;
    i = (i + 1) & 4095;
  }
  benchmark::DoNotOptimize(hits);
}
BENCHMARK(BM_HashLookupOpenAddressing);

}  // namespace
