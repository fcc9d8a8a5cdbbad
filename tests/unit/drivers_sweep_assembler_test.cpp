// Sweep assembler on synthetic packet streams: cuts at the configured azimuth, slices, packet loss and jumps,
// pool behaviour, and no allocation per packet in steady state (counted by replacing global operator new, or
// through the sanitizer allocator hooks in sanitizer builds).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

#include "liwo/drivers/sweep_assembler.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"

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
// Every heap allocation of this test program passes here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop
#endif

namespace {

using namespace liwo::velodyne;
using Packet = std::array<uint8_t, 1206>;

double wrap360(double d) {
  d = std::fmod(d, 360.0);
  return d < 0 ? d + 360.0 : d;
}

// A sensor turning at constant speed: every laser returns at 10 m.
class Stream {
 public:
  Stream(Model m, ReturnMode mode, double rpm, double az0_deg)
      : model_(m), mode_(mode), enc_(m, mode), deg_per_ns_(rpm * 6.0 * 1e-9), az0_(az0_deg) {}

  Packet next() {
    Packet p{};
    const uint32_t ts_us = static_cast<uint32_t>((t0_ns_ + firing_ * sequencePeriodNs(model_)) / 1000);
    bool done = false;
    while (!done) {
      FiringSequence s;
      s.azimuth_deg =
          wrap360(az0_ + jump_deg_ + deg_per_ns_ * static_cast<double>(firing_ * sequencePeriodNs(model_)));
      s.range_m.fill(10.f);
      done = enc_.add(s, ts_us, p);
      if (mode_ == ReturnMode::Dual && !done) {
        s.range_m.fill(12.f);  // a distinct strongest return
        done = enc_.add(s, ts_us, p);
      }
      ++firing_;
    }
    return p;
  }
  void skipPackets(int n) { firing_ += static_cast<int64_t>(n) * firingsPerPacket(model_, mode_); }
  void jumpAzimuth(double deg) { jump_deg_ += deg; }
  void restartClock() { t0_ns_ -= 10'000'000; }  // 10 ms back
  int64_t firingsPerRotation() const {
    return static_cast<int64_t>(360.0 / (deg_per_ns_ * sequencePeriodNs(model_)));
  }

 private:
  Model model_;
  ReturnMode mode_;
  PacketEncoder enc_;
  double deg_per_ns_;
  double az0_;
  double jump_deg_ = 0;
  int64_t firing_ = 0;
  int64_t t0_ns_ = 1'000'000'000;  // 1 s past the hour
};

struct Collected {
  std::vector<liwo::Sweep> sweeps;
  std::vector<bool> partial;
};

void drain(SweepAssembler& a, Collected& c) {
  while (auto h = a.pop()) {
    c.sweeps.push_back(*h.sweep);
    c.partial.push_back(h.partial);
    a.release(h);
  }
}

double azimuthOf(const liwo::Point& p) {
  return wrap360(-std::atan2(p.y, p.x) * 180.0 / M_PI);
}

TEST(SweepAssembler, CutsWholeRotationsAtZero) {
  Stream s(Model::VLP16, ReturnMode::Strongest, 600, 180.0);
  PacketDecoder dec({.model = Model::VLP16});
  SweepAssembler a(Model::VLP16);
  Collected c;
  const int packets = static_cast<int>(3.7 * s.firingsPerRotation() / 24);
  for (int i = 0; i < packets; ++i) {
    const Packet p = s.next();
    ASSERT_TRUE(a.addPacket(dec, p, 0));
    drain(a, c);
  }
  a.flush();
  drain(a, c);
  ASSERT_EQ(c.sweeps.size(), 5u);  // half, whole, whole, whole, a fifth
  EXPECT_TRUE(c.partial[0]);
  EXPECT_TRUE(c.partial[4]);
  for (int i = 1; i <= 3; ++i) {
    const auto& sw = c.sweeps[i];
    EXPECT_FALSE(c.partial[i]);
    EXPECT_EQ(sw.seq, static_cast<uint64_t>(i));
    // 600 rpm: 100 ms per rotation = 1808.4 firings of 16 lasers.
    EXPECT_NEAR(static_cast<double>(sw.points.size()), 16 * 1808.4, 16.0);
    EXPECT_EQ(sw.t_begin_ns, sw.points.front().t_ns);
    EXPECT_EQ(sw.t_end_ns, sw.points.back().t_ns);
    EXPECT_NEAR((sw.t_end_ns - sw.t_begin_ns) * 1e-6, 100.0, 0.1);
    EXPECT_LT(azimuthOf(sw.points.front()), 0.25);
    // Whole firing sequences stay together: the last one starts before the cut, its later lasers may pass it.
    EXPECT_NEAR(std::remainder(azimuthOf(sw.points.back()), 360.0), 0.0, 0.25);
    for (size_t k = 1; k < sw.points.size(); ++k) ASSERT_GE(sw.points[k].t_ns, sw.points[k - 1].t_ns);
  }
  // Consecutive sweeps join without overlap or gap: next begin = previous end + one firing slot.
  EXPECT_NEAR(static_cast<double>(c.sweeps[2].t_begin_ns - c.sweeps[1].t_end_ns), 55296.0 - 15 * 2304.0, 1500.0);
  EXPECT_EQ(a.stats().complete, 3u);
  EXPECT_EQ(a.stats().partial, 2u);
  EXPECT_EQ(a.stats().time_gaps + a.stats().azimuth_jumps, 0u);
}

TEST(SweepAssembler, ConfigurableCutAndSlices) {
  Stream s(Model::HDL32E, ReturnMode::Strongest, 600, 10.0);
  PacketDecoder dec({.model = Model::HDL32E});
  SweepAssemblerConfig cfg;
  cfg.cut_azimuth_deg = 90.0;
  cfg.slices_per_rotation = 4;
  SweepAssembler a(Model::HDL32E, cfg);
  Collected c;
  for (int i = 0; i < 2.2 * s.firingsPerRotation() / 12; ++i) {
    a.addPacket(dec, s.next(), 0);
    drain(a, c);
  }
  ASSERT_GE(c.sweeps.size(), 8u);
  EXPECT_TRUE(c.partial[0]);  // 10 -> 90 deg
  const double firings_per_slice = 1e9 / 10 / 46080.0 / 4;
  for (size_t i = 1; i < c.sweeps.size(); ++i) {
    EXPECT_FALSE(c.partial[i]);
    const auto& sw = c.sweeps[i];
    EXPECT_NEAR(static_cast<double>(sw.points.size()), 32 * firings_per_slice, 33.0);
    // Slice k starts at 90 + 90 k.
    const double start = wrap360(90.0 + 90.0 * static_cast<double>(i - 1));
    EXPECT_NEAR(std::remainder(azimuthOf(sw.points.front()) - start, 360.0), 0.0, 0.3) << i;
    EXPECT_NEAR((sw.t_end_ns - sw.t_begin_ns) * 1e-6, 25.0, 0.1);
    EXPECT_EQ(sw.seq, i);
  }
}

TEST(SweepAssembler, PacketLossEndsSweepAsPartial) {
  Stream s(Model::VLP16, ReturnMode::Dual, 600, 0.5);
  PacketDecoder dec({.model = Model::VLP16});
  SweepAssembler a(Model::VLP16);
  Collected c;
  const int per_rotation = static_cast<int>(s.firingsPerRotation() / 12);
  for (int i = 0; i < 3 * per_rotation; ++i) {
    if (i == per_rotation + per_rotation / 2) s.skipPackets(1);  // lost in the middle of rotation 2
    a.addPacket(dec, s.next(), 0);
    drain(a, c);
  }
  EXPECT_EQ(a.stats().time_gaps, 1u);
  ASSERT_GE(c.sweeps.size(), 3u);
  // Rotation 1 (started at 0.5 deg: partial), rotation 2 cut by the loss into two partial sweeps.
  EXPECT_TRUE(c.partial[0]);
  EXPECT_TRUE(c.partial[1]);
  EXPECT_TRUE(c.partial[2]);
  EXPECT_EQ(a.stats().complete, 0u);
  // Dual: two distinct returns per laser.
  EXPECT_NEAR(static_cast<double>(c.sweeps[1].points.size() + c.sweeps[2].points.size()), 2 * 16 * (1808.4 - 12),
              2 * 16 * 2.0);
}

TEST(SweepAssembler, ToleratedGapKeepsSweepWhenRotationIsConsistent) {
  // A field-of-view limited sensor: 30 packets missing every rotation, but the azimuth agrees with the clock.
  Stream s(Model::VLP32C, ReturnMode::Strongest, 600, 1.0);
  PacketDecoder dec({.model = Model::VLP32C});
  SweepAssemblerConfig cfg;
  cfg.max_gap_ns = 60'000'000;
  SweepAssembler a(Model::VLP32C, cfg);
  Collected c;
  const int per_rotation = static_cast<int>(s.firingsPerRotation() / 12);
  for (int i = 0; i < 3 * per_rotation; ++i) {
    if (i % per_rotation == per_rotation / 2) s.skipPackets(30);
    a.addPacket(dec, s.next(), 0);
    drain(a, c);
  }
  EXPECT_GE(a.stats().time_gaps, 2u);
  EXPECT_EQ(a.stats().azimuth_jumps, 0u);
  EXPECT_GE(a.stats().complete, 1u);
  // ... but a gap whose azimuth disagrees with the elapsed time ends the sweep.
  s.skipPackets(30);
  s.jumpAzimuth(40.0);
  a.addPacket(dec, s.next(), 0);
  EXPECT_EQ(a.stats().azimuth_jumps, 1u);
}

TEST(SweepAssembler, AzimuthJumpAndClockRestartEndSweeps) {
  Stream s(Model::HDL32E, ReturnMode::Strongest, 600, 0.2);
  PacketDecoder dec({.model = Model::HDL32E});
  SweepAssembler a(Model::HDL32E);
  for (int i = 0; i < 50; ++i) a.addPacket(dec, s.next(), 0);
  s.jumpAzimuth(25.0);
  for (int i = 0; i < 50; ++i) a.addPacket(dec, s.next(), 0);
  EXPECT_EQ(a.stats().azimuth_jumps, 1u);
  EXPECT_EQ(a.stats().time_gaps, 0u);
  s.restartClock();
  for (int i = 0; i < 50; ++i) a.addPacket(dec, s.next(), 0);
  EXPECT_EQ(a.stats().time_gaps, 1u);
  EXPECT_EQ(a.readyCount(), 2u);  // the two sweeps ended by the discontinuities
  EXPECT_EQ(a.stats().partial, 2u);
}

TEST(SweepAssembler, EmitPartialOffDropsPartialSweeps) {
  Stream s(Model::VLP16, ReturnMode::Strongest, 1200, 200.0);
  PacketDecoder dec({.model = Model::VLP16});
  SweepAssemblerConfig cfg;
  cfg.emit_partial = false;
  SweepAssembler a(Model::VLP16, cfg);
  Collected c;
  for (int i = 0; i < 2.5 * s.firingsPerRotation() / 24; ++i) {
    a.addPacket(dec, s.next(), 0);
    drain(a, c);
  }
  a.flush();
  drain(a, c);
  ASSERT_EQ(c.sweeps.size(), 2u);
  EXPECT_FALSE(c.partial[0] || c.partial[1]);
  EXPECT_EQ(c.sweeps[0].seq, 0u);
  EXPECT_EQ(a.stats().partial, 2u);
  EXPECT_NEAR(static_cast<double>(c.sweeps[0].points.size()), 16 * 904.2, 16);  // 1200 rpm: 50 ms
}

TEST(SweepAssembler, SlowConsumerLosesOldestSweepsAndHeldSweepsStayIntact) {
  Stream s(Model::VLP16, ReturnMode::Strongest, 1200, 0.1);
  PacketDecoder dec({.model = Model::VLP16});
  SweepAssemblerConfig cfg;
  cfg.pool_size = 4;
  SweepAssembler a(Model::VLP16, cfg);
  const int per_rotation = static_cast<int>(s.firingsPerRotation() / 24);
  for (int i = 0; i < 2 * per_rotation + 5; ++i) a.addPacket(dec, s.next(), 0);
  const SweepHandle held = a.pop();  // consumer takes one and keeps it
  ASSERT_TRUE(held);
  const uint64_t held_seq = held.sweep->seq;
  const size_t held_size = held.sweep->points.size();
  const liwo::Point held_first = held.sweep->points.front();
  for (int i = 0; i < 6 * per_rotation; ++i) a.addPacket(dec, s.next(), 0);  // and never pops again
  EXPECT_GT(a.stats().dropped_sweeps, 0u);
  EXPECT_EQ(held.sweep->seq, held_seq);
  EXPECT_EQ(held.sweep->points.size(), held_size);
  EXPECT_EQ(held.sweep->points.front().t_ns, held_first.t_ns);
  // The ready sweeps that remain are the newest ones, in order.
  const SweepHandle h1 = a.pop();
  const SweepHandle h2 = a.pop();
  ASSERT_TRUE(h1 && h2);
  EXPECT_EQ(h2.sweep->seq, h1.sweep->seq + 1);
  // Three sweeps are out and one is filling: each finished sweep is now recycled at once, and the held ones
  // are never touched.
  const uint64_t dropped = a.stats().dropped_sweeps;
  for (int i = 0; i < 3 * per_rotation; ++i) a.addPacket(dec, s.next(), 0);
  EXPECT_GE(a.stats().dropped_sweeps, dropped + 2);
  EXPECT_FALSE(a.pop());
  EXPECT_EQ(held.sweep->points.size(), held_size);
  EXPECT_EQ(h1.sweep->seq + 1, h2.sweep->seq);
  // Released sweeps are reused: the consumer gets sweeps again.
  a.release(held);
  a.release(h1);
  a.release(h2);
  for (int i = 0; i < 2 * per_rotation; ++i) a.addPacket(dec, s.next(), 0);
  EXPECT_GE(a.readyCount(), 2u);
}

TEST(SweepAssembler, NoAllocationPerPacketInSteadyState) {
  for (ReturnMode mode : {ReturnMode::Strongest, ReturnMode::Dual}) {
    Stream s(Model::HDL32E, mode, 600, 0.0);
    PacketDecoder dec({.model = Model::HDL32E});
    SweepAssembler a(Model::HDL32E);
    const int per_rotation = static_cast<int>(s.firingsPerRotation() / firingsPerPacket(Model::HDL32E, mode));
    std::vector<Packet> packets;
    for (int i = 0; i < 14 * per_rotation; ++i) packets.push_back(s.next());
    uint64_t sweeps = 0, points = 0;
    auto run = [&](int from, int to) {
      for (int i = from; i < to; ++i) {
        a.addPacket(dec, packets[i], 0);
        while (const SweepHandle h = a.pop()) {
          ++sweeps;
          points += h.sweep->points.size();
          a.release(h);
        }
      }
    };
    run(0, 4 * per_rotation);  // warm-up: every pool sweep used once
    const uint64_t before = g_allocations.load();
    run(4 * per_rotation, 14 * per_rotation);
    const uint64_t allocations = g_allocations.load() - before;
    EXPECT_EQ(allocations, 0u) << "mode " << static_cast<int>(mode);
    EXPECT_EQ(a.stats().capacity_growths, 0u);
    EXPECT_GE(sweeps, 13u);
    EXPECT_GT(points, 13u * 60000);
  }
}

TEST(SweepAssembler, AllocationCounterWorks) {
  // The vector escapes through a volatile pointer, so the compiler may not elide either allocation.
  static std::vector<int>* volatile escaped = nullptr;
  const uint64_t before = g_allocations.load();
  escaped = new std::vector<int>(100);
  const uint64_t counted = g_allocations.load() - before;
  delete escaped;
  EXPECT_EQ(counted, 2u);
}

}  // namespace
