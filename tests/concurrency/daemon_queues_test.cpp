// Two-thread stress of the SPSC links (run under TSan in CI): nothing is lost, duplicated, reordered or
// overwritten while in flight, and every sweep is either processed or counted as dropped.
#include <gtest/gtest.h>

#include <atomic>
#include <liwo/daemon/queues.hpp>
#include <thread>
#include <vector>

namespace {

using namespace liwo::daemon;
using namespace std::chrono_literals;

TEST(DaemonSampleQueueStress, EverySampleArrivesOnceAndInOrder) {
  constexpr int64_t kN = 200000;
  SampleQueue<liwo::ImuSample> q(64);  // small, so the producer often finds it full
  std::atomic<uint64_t> full_events{0};
  std::thread producer([&] {
    liwo::ImuSample s;
    for (int64_t i = 0; i < kN; ++i) {
      s.t_ns = i;
      s.gyro_radps.x() = static_cast<double>(i);
      while (!q.push(s)) {
        full_events.fetch_add(1, std::memory_order_relaxed);  // refused, not dropped: retry
        std::this_thread::yield();
      }
    }
  });
  int64_t expected = 0;
  liwo::ImuSample out;
  while (expected < kN) {
    if (!q.popFor(out, 1s)) break;
    ASSERT_EQ(out.t_ns, expected);
    ASSERT_EQ(out.gyro_radps.x(), static_cast<double>(expected));
    ++expected;
  }
  producer.join();
  EXPECT_EQ(expected, kN);
  EXPECT_EQ(q.depth(), 0u);
}

TEST(DaemonSweepChannelStress, ProcessedPlusDroppedEqualsProduced) {
  constexpr uint64_t kN = 20000;
  constexpr size_t kPoints = 32;
  std::atomic<uint64_t> dropped{0};
  SweepChannel ch(4, 2, kPoints, dropped);
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (uint64_t seq = 1; seq <= kN; ++seq) {
      SweepSlot* s = ch.acquire();
      if (s == nullptr) continue;  // counted by the channel
      s->sweep.seq = seq;
      s->sweep.points.resize(kPoints);
      for (auto& p : s->sweep.points) p.t_ns = static_cast<int64_t>(seq);
      ch.commit(s);
      if (seq % 1000 == 0) std::this_thread::sleep_for(100us);
    }
    done.store(true, std::memory_order_release);
  });
  uint64_t processed = 0, last_seq = 0;
  for (;;) {
    SweepSlot* s = ch.take(1ms);
    if (s == nullptr) {
      if (done.load(std::memory_order_acquire) && ch.depth() == 0) break;
      continue;
    }
    ASSERT_GT(s->sweep.seq, last_seq);  // FIFO, and drops only ever skip older sweeps
    last_seq = s->sweep.seq;
    ASSERT_EQ(s->sweep.points.size(), kPoints);
    for (const auto& p : s->sweep.points) ASSERT_EQ(p.t_ns, static_cast<int64_t>(s->sweep.seq));  // not shared
    ++processed;
    if (processed % 7 == 0) std::this_thread::sleep_for(50us);  // a slow estimator forces drops
    ch.recycle(s);
  }
  producer.join();
  EXPECT_EQ(processed + dropped.load(), kN);
  EXPECT_GT(processed, 0u);
  EXPECT_EQ(ch.depth(), 0u);
}

}  // namespace
