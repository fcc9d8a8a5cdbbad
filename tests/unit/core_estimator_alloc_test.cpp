// Issue #6: no allocation on the path from packet to pose in steady state. A simulated drive (urban_loop) goes
// through the Estimator in each mode; heap allocations are counted (global operator new, or the sanitizer
// allocator hooks in sanitizer builds) around every processSweep / addImu / addWheel call, and sweeps 20..60
// must allocate nothing. The count per sweep is printed so a regression names the sweeps that allocate.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include "liwo/core/estimator.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"
#include "test_data.hpp"

namespace {
std::atomic<uint64_t> g_allocations{0};
}  // namespace

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
// Sanitizers own operator new; count through their allocator hooks instead.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*)(const volatile void*, size_t),
                                                         void (*)(const volatile void*));
namespace {
void countMalloc(const volatile void*, size_t) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
}
void ignoreFree(const volatile void*) {}
[[maybe_unused]] const int g_hooks_installed = __sanitizer_install_malloc_and_free_hooks(countMalloc, ignoreFree);
}  // namespace
#else
// Every heap allocation of this test program passes here (all forms, so new/delete pairs always match).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  return operator new(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n == 0 ? 1 : n);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept {
  return operator new(n, t);
}
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return operator new(n, a);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop
#endif

namespace liwo {
namespace {

namespace fs = std::filesystem;

// One sweep with the IMU and wheel samples that arrive before it, all in memory so reading costs nothing later.
struct Step {
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  Sweep sweep;
};

struct Drive {
  Extrinsics extrinsics;
  std::vector<Step> steps;
};

constexpr int kFirstCounted = 20, kLastCounted = 60;

class CoreEstimatorAlloc : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path dir = fs::temp_directory_path() / ("liwo_core_alloc_test_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    sim::SimOptions opt;
    opt.seed = 1;
    // LIWO_ALLOC_TEST_DURATION_S: a longer drive shows how often map growth allocates after sweep 60.
    const char* d = std::getenv("LIWO_ALLOC_TEST_DURATION_S");
    opt.duration_s = d != nullptr && *d != '\0' ? std::atof(d) : 7.5;
    opt.out_dir = dir;
    opt.dbc_path = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
    opt.generator = "core estimator alloc test";
    sim::runSimulation(sim::loadScene("urban_loop"), opt);
    drive_ = new Drive;
    RecordingReader rec(dir);
    drive_->extrinsics = recordingExtrinsics(rec.manifest());
    const auto& imu = rec.imu();
    const auto& wheel = rec.wheel();
    std::size_t ni = 0, nw = 0;
    Step st;
    while (rec.nextSweep(st.sweep)) {
      st.imu.clear();
      st.wheel.clear();
      while (ni < imu.size() && (ni == 0 || imu[ni - 1].t_ns <= st.sweep.t_end_ns)) st.imu.push_back(imu[ni++]);
      while (nw < wheel.size() && (nw == 0 || wheel[nw - 1].t_ns <= st.sweep.t_end_ns))
        st.wheel.push_back(wheel[nw++]);
      drive_->steps.push_back(st);
    }
    fs::remove_all(dir);
  }
  static void TearDownTestSuite() {
    delete drive_;
    drive_ = nullptr;
  }

  // Allocations per step (sample feeding + processSweep) of one run; -1 for steps whose sweep was not estimated.
  static std::vector<int64_t> run(Mode mode, const EstimatorConfig& base, uint64_t* accepted) {
    EstimatorConfig cfg = base;
    cfg.mode = mode;
    cfg.extrinsics = drive_->extrinsics;
    Estimator est(cfg);
    std::vector<int64_t> per_step;
    per_step.reserve(drive_->steps.size());
    for (const Step& st : drive_->steps) {
      const uint64_t a0 = g_allocations.load();
      for (const ImuSample& s : st.imu) est.addImu(s);
      for (const WheelSample& s : st.wheel) est.addWheel(s);
      const SweepResult r = est.processSweep(st.sweep);
      const uint64_t a1 = g_allocations.load();
      per_step.push_back(r.accepted ? static_cast<int64_t>(a1 - a0) : -1);
    }
    *accepted = est.counters().sweeps_accepted;
    return per_step;
  }

  // Allocations in sweeps kFirstCounted..kLastCounted, printed with the sweeps that allocate.
  static int64_t countSteadyState(Mode mode, const EstimatorConfig& cfg, uint64_t* accepted,
                                  std::string* listing) {
    const std::vector<int64_t> n = run(mode, cfg, accepted);
    int64_t total = 0;
    for (int k = kFirstCounted; k <= kLastCounted; ++k) {
      EXPECT_GE(n[k], 0) << modeName(mode) << ": sweep " << k << " was not estimated";
      total += std::max<int64_t>(n[k], 0);
      char item[48];
      std::snprintf(item, sizeof item, " %d:%lld", k, static_cast<long long>(n[k]));
      if (n[k] != 0) *listing += item;
    }
    int64_t later = 0, later_sweeps = 0;  // after the asserted window: growth only (printed, not asserted)
    for (std::size_t k = kLastCounted + 1; k < n.size(); ++k) {
      later += std::max<int64_t>(n[k], 0);
      later_sweeps += n[k] > 0;
    }
    std::printf("%s/%s: sweeps %d..%zu: %lld allocations in %lld sweeps\n", std::string(modeName(mode)).c_str(),
                std::string(solverBackendName(cfg.solver.backend)).c_str(), kLastCounted + 1, n.size() - 1,
                static_cast<long long>(later), static_cast<long long>(later_sweeps));
    std::string head;
    for (int k = 0; k < kFirstCounted; ++k) {
      char item[32];
      std::snprintf(item, sizeof item, " %lld", static_cast<long long>(n[k]));
      head += item;
    }
    std::printf(
        "%s/%s: allocations in sweeps %d..%d: %lld (%.1f per sweep; nonzero:%s); warm-up sweeps 0..%d:%s\n",
        std::string(modeName(mode)).c_str(), std::string(solverBackendName(cfg.solver.backend)).c_str(),
        kFirstCounted, kLastCounted, static_cast<long long>(total),
        static_cast<double>(total) / (kLastCounted - kFirstCounted + 1),
        listing->empty() ? " none" : listing->c_str(), kFirstCounted - 1, head.c_str());
    return total;
  }

  static void expectNoAllocation(Mode mode, EstimatorConfig cfg) {
    ASSERT_GT(drive_->steps.size(), static_cast<std::size_t>(kLastCounted));
    cfg.solver.backend = SolverBackend::kLm;
    uint64_t accepted = 0;
    std::string listing;
    const int64_t total = countSteadyState(mode, cfg, &accepted, &listing);
    EXPECT_EQ(total, 0) << modeName(mode) << " sweeps allocating (sweep:count):" << listing;
    EXPECT_GT(accepted, static_cast<uint64_t>(kLastCounted - 15));
  }
  static Drive* drive_;
};
Drive* CoreEstimatorAlloc::drive_ = nullptr;

TEST_F(CoreEstimatorAlloc, CounterSeesAnAllocation) {
  // The counter must be able to fail: a vector that has to grow is seen.
  const uint64_t a0 = g_allocations.load();
  std::vector<double>* v = new std::vector<double>(100);
  const uint64_t a1 = g_allocations.load();
  delete v;
  EXPECT_GE(a1 - a0, 2u);
}

TEST_F(CoreEstimatorAlloc, CeresBackendAllocatesEverySweep) {
  // The reference backend builds a ceres::Problem per round: the counter must see the estimator's allocations.
  for (const Mode m : {Mode::kLidar, Mode::kLio, Mode::kLiwo}) {
    EstimatorConfig cfg;
    cfg.solver.backend = SolverBackend::kCeres;
    uint64_t accepted = 0;
    std::string listing;
    EXPECT_GT(countSteadyState(m, cfg, &accepted, &listing), kLastCounted - kFirstCounted) << modeName(m);
  }
}

TEST_F(CoreEstimatorAlloc, LidarSteadyStateAllocatesNothing) {
  expectNoAllocation(Mode::kLidar, EstimatorConfig{});
}
TEST_F(CoreEstimatorAlloc, LioSteadyStateAllocatesNothing) {
  expectNoAllocation(Mode::kLio, EstimatorConfig{});
}
TEST_F(CoreEstimatorAlloc, LiwoSteadyStateAllocatesNothing) {
  expectNoAllocation(Mode::kLiwo, EstimatorConfig{});
}

}  // namespace
}  // namespace liwo
