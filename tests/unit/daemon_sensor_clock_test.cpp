// SensorClock: the host -> IMU clock offset follows the smallest transport delay of a ~2 s window, ignores
// queueing jitter, follows slow changes once the old minimum leaves the window, absorbs jumps of the IMU's
// clock, and re-anchors at once on steps of the host clock.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <liwo/daemon/receivers.hpp>
#include <random>
#include <thread>

namespace liwo::daemon {

// Leaves the IMU thread's publish half done: the next slot partly written, the generation not yet bumped.
struct SensorClockTestAccess {
  static void stopInMidPublish(SensorClock& c) {
    SensorClock::Slot& s = c.slots_[(c.generation_.load() + 1) % SensorClock::kSlots];
    s.ref_ns.store(-1);
    s.offset_ns.store(-1);
  }
};

namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kSec = 1'000'000'000;
// The IMU clock runs this far ahead of the host clock (sensor = host + kTrueOffset).
constexpr int64_t kTrueOffset = 1'234'567'890'123;
constexpr int64_t kHost0 = 1'700'000'000 * kSec;

// One sample sent at host time `host_send` that spent `delay` in transit.
void feed(SensorClock& c, int64_t host_send, int64_t delay, int64_t offset = kTrueOffset) {
  c.observe(host_send + offset, host_send + delay);
}

TEST(SensorClock, UnknownUntilObservedAndIdentityMeanwhile) {
  SensorClock c;
  EXPECT_FALSE(c.known());
  EXPECT_EQ(c.toSensor(12345), 12345);
  feed(c, kHost0, 2 * kMs);
  EXPECT_TRUE(c.known());
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 2 * kMs);
  EXPECT_EQ(c.jumps(), 0u);
}

TEST(SensorClock, ConvergesToTheMinimumDelay) {
  SensorClock c;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int64_t> jitter(0, 3 * kMs);
  const int64_t min_delay = 300'000;  // 0.3 ms
  for (int i = 0; i < 1000; ++i) {    // 1 s at 1 kHz; the fastest datagram is number 500
    const int64_t delay = i == 500 ? min_delay : min_delay + 1 + jitter(rng);
    feed(c, kHost0 + i * kMs, delay);
  }
  EXPECT_EQ(c.offsetNs(), kTrueOffset - min_delay);
  // A host stamp maps to sensor time within the minimum delay of the truth.
  EXPECT_EQ(c.toSensor(kHost0 + 5 * kSec), kHost0 + 5 * kSec + kTrueOffset - min_delay);
  EXPECT_EQ(c.jumps(), 0u);
}

TEST(SensorClock, JitterDoesNotMoveIt) {
  SensorClock c;
  std::mt19937 rng(11);
  std::uniform_int_distribution<int64_t> jitter(0, 20 * kMs);  // bursts of queueing, up to 20 ms
  const int64_t min_delay = 1 * kMs;
  // Every 100 ms one datagram gets through with the minimum delay, the others are delayed by up to 20 ms.
  for (int i = 0; i < 10'000; ++i) {
    const int64_t delay = i % 100 == 0 ? min_delay : min_delay + jitter(rng);
    feed(c, kHost0 + i * kMs, delay);
    if (i >= 1) {
      ASSERT_EQ(c.offsetNs(), kTrueOffset - min_delay) << "sample " << i;
      ASSERT_EQ(c.rate(), 1.0) << "sample " << i << ": jitter read as a skew";
    }
  }
}

TEST(SensorClock, FollowsALargerMinimumAfterTheWindow) {
  SensorClock c;
  for (int i = 0; i < 1000; ++i) feed(c, kHost0 + i * kMs, 1 * kMs);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 1 * kMs);
  // The path got slower (5 ms): the old minimum stays for the window, then the new one takes over.
  int64_t t = kHost0 + 1000 * kMs;
  for (int i = 0; i < 1000; ++i, t += kMs) feed(c, t, 5 * kMs);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 1 * kMs) << "within the window the old minimum holds";
  for (int i = 0; i < 2000; ++i, t += kMs) feed(c, t, 5 * kMs);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 5 * kMs);
  EXPECT_EQ(c.jumps(), 0u);
}

TEST(SensorClock, FollowsSlowDrift) {
  SensorClock c;
  // The sensor clock runs 100 ppm fast: after 10 s it is 1 ms ahead; the estimate lags by at most the window.
  for (int i = 0; i <= 10'000; ++i) {
    const int64_t host = kHost0 + i * kMs;
    feed(c, host, 500'000, kTrueOffset + (i * kMs) / 10'000);
  }
  const int64_t truth = kTrueOffset + kSec / 1000 - 500'000;
  EXPECT_LE(c.offsetNs(), truth);
  EXPECT_GE(c.offsetNs(), truth - 2 * kSec / 10'000 - 1);  // 2 s window x 100 ppm
}

TEST(SensorClock, SensorClockJumpIsAbsorbed) {
  SensorClock c;
  for (int i = 0; i < 500; ++i) feed(c, kHost0 + i * kMs, 2 * kMs);
  ASSERT_EQ(c.offsetNs(), kTrueOffset - 2 * kMs);
  // The IMU's clock steps back by 10 s (e.g. a PTP re-lock): the estimator clock does not. The sample's time is
  // corrected to the window's estimate (as if it had the minimum delay), and so is every later one.
  const int64_t stepped = kTrueOffset - 10 * kSec;
  const int64_t host_send = kHost0 + 500 * kMs;
  EXPECT_EQ(c.observe(host_send + stepped, host_send + 3 * kMs), host_send + 3 * kMs + kTrueOffset - 2 * kMs);
  EXPECT_EQ(c.jumps(), 1u);
  EXPECT_EQ(c.reanchors(), 0u);
  // That sample was 1 ms slower than the window's fastest: the corrected clock runs 1 ms ahead from here on (the
  // price of correcting at once), and the host mapping follows it through the window.
  EXPECT_EQ(c.correctionNs(), 10 * kSec + kMs);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 2 * kMs) << "host stamps map as before";
  for (int i = 501; i < 600; ++i) {
    const int64_t t = kHost0 + i * kMs;
    ASSERT_EQ(c.observe(t + stepped, t + 2 * kMs), t + kTrueOffset + kMs) << "sample " << i;
  }
  EXPECT_EQ(c.jumps(), 1u);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - kMs);
  // +1 h (the fault table's case): absorbed the same way. A 0.9 s delay spike is not a jump (below 1 s).
  const int64_t t600 = kHost0 + 600 * kMs;
  EXPECT_EQ(c.observe(t600 + stepped + 3600 * kSec, t600 + 2 * kMs), t600 + kTrueOffset + kMs);
  EXPECT_EQ(c.jumps(), 2u);
  const int64_t t601 = kHost0 + 601 * kMs;
  EXPECT_EQ(c.observe(t601 + stepped + 3600 * kSec, t601 + 900 * kMs), t601 + kTrueOffset + kMs);
  EXPECT_EQ(c.jumps(), 2u);
  EXPECT_EQ(c.reanchors(), 0u);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - kMs);
}

TEST(SensorClock, HostClockStepReanchorsWithoutTouchingSensorTime) {
  SensorClock c;
  const int64_t mono0 = 5 * kSec;  // CLOCK_MONOTONIC runs steadily beside CLOCK_REALTIME
  for (int i = 0; i < 500; ++i) {
    const int64_t t = kHost0 + i * kMs;
    c.observe(t + kTrueOffset, t + 2 * kMs, mono0 + i * kMs + 2 * kMs);
  }
  ASSERT_EQ(c.offsetNs(), kTrueOffset - 2 * kMs);
  // NTP steps CLOCK_REALTIME forward by 30 s; the IMU and CLOCK_MONOTONIC do not move.
  for (int i = 500; i < 600; ++i) {
    const int64_t t = kHost0 + i * kMs;
    const int64_t sensor = t + kTrueOffset;
    ASSERT_EQ(c.observe(sensor, t + 30 * kSec + 2 * kMs, mono0 + i * kMs + 2 * kMs), sensor) << "sample " << i;
  }
  EXPECT_EQ(c.reanchors(), 1u);
  EXPECT_EQ(c.jumps(), 0u);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 30 * kSec - 2 * kMs) << "new host stamps map onto the same sensor time";
}

TEST(SensorClock, LongSilenceForgetsTheOldWindow) {
  SensorClock c;
  for (int i = 0; i < 100; ++i) feed(c, kHost0 + i * kMs, 1 * kMs);
  // 10 s without data (IMU unplugged), then a slower path: the new minimum is used at once.
  feed(c, kHost0 + 10 * kSec, 4 * kMs);
  EXPECT_EQ(c.offsetNs(), kTrueOffset - 4 * kMs);
  EXPECT_EQ(c.jumps(), 0u);
}

// liwo-replay --rate R with the recorded sensor times: the IMU's clock advances R s per host second. Host stamps
// (CAN frames, the Velodyne hour) must map onto the replayed sensor time, not onto host time plus an offset.
class SensorClockRate : public ::testing::TestWithParam<double> {};

TEST_P(SensorClockRate, HostStampsFollowTheReplayedSensorTime) {
  const double rate = GetParam();
  SensorClock c;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int64_t> jitter(0, 3 * kMs);
  const int64_t min_delay = 300'000;
  const int64_t sensor0 = kHost0 + kTrueOffset;
  const auto sensorAt = [&](int64_t host) {
    return sensor0 + static_cast<int64_t>(std::llround(rate * static_cast<double>(host - kHost0)));
  };
  // 20 s of host time at 200 Hz of host time; every 20th datagram has the minimum delay.
  double worst_after_2s_ms = 0.0;
  for (int i = 0; i < 4000; ++i) {
    const int64_t host_send = kHost0 + i * 5 * kMs;
    const int64_t delay = i % 20 == 0 ? min_delay : min_delay + 1 + jitter(rng);
    ASSERT_EQ(c.observe(sensorAt(host_send), host_send + delay), sensorAt(host_send)) << "sample " << i;
    if (i >= 400) {  // from 2 s on: a host stamp maps to the sensor time of that instant (minus the minimum delay)
      const int64_t probe = host_send + delay;
      const double err_ms = 1e-6 * static_cast<double>(c.toSensor(probe) - sensorAt(probe));
      worst_after_2s_ms = std::max(worst_after_2s_ms, std::abs(err_ms + 1e-6 * rate * min_delay));
    }
  }
  EXPECT_NEAR(c.rate(), rate, 1e-4);
  EXPECT_LT(worst_after_2s_ms, 1.0);
  EXPECT_EQ(c.jumps(), 0u) << "the drift against the host clock before the rate was known read as a step";
  EXPECT_EQ(c.reanchors(), 0u);
}

INSTANTIATE_TEST_SUITE_P(ReplayRates, SensorClockRate, ::testing::Values(0.1, 0.25, 0.5, 2.0, 4.0));

TEST(SensorClock, LoopedReplayAtHalfRateKeepsTheRateAcrossTheStep) {
  SensorClock c;
  const double rate = 0.5;
  int64_t sensor = kHost0 + kTrueOffset;
  for (int i = 0; i < 1000; ++i, sensor += 2'500'000) c.observe(sensor, kHost0 + i * 5 * kMs + kMs);
  ASSERT_DOUBLE_EQ(c.rate(), rate);
  // --loop: the recording starts again, its sensor time 2.5 s back. One jump, absorbed; the rate stays.
  sensor -= 2'500 * kMs;
  for (int i = 1000; i < 2000; ++i, sensor += 2'500'000) c.observe(sensor, kHost0 + i * 5 * kMs + kMs);
  EXPECT_EQ(c.jumps(), 1u);
  EXPECT_DOUBLE_EQ(c.rate(), rate);
  const int64_t last_host = kHost0 + 1999 * 5 * kMs + kMs;
  EXPECT_NEAR(static_cast<double>(c.toSensor(last_host + 100 * kMs) - c.toSensor(last_host)), 50.0 * kMs, 1e3);
}

// Under SCHED_FIFO on one CPU a receiver can preempt the IMU thread inside publish() and then run until it
// yields: a reader that waited for the writer (a seqlock) would spin forever. Here it answers at once, from the
// last complete map.
TEST(SensorClock, ReaderNeverWaitsForAWriterInMidPublish) {
  SensorClock c;
  for (int i = 0; i < 100; ++i) feed(c, kHost0 + i * kMs, 1 * kMs);
  const int64_t before = c.toSensor(kHost0 + kSec);
  SensorClockTestAccess::stopInMidPublish(c);
  std::atomic<bool> returned{false};
  int64_t during = 0;
  std::thread reader([&] {
    during = c.toSensor(kHost0 + kSec);
    returned.store(true);
  });
  for (int i = 0; i < 200 && !returned.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (!returned.load()) {
    reader.detach();  // spinning for good: the test process ends with it
    FAIL() << "toSensor() waits for the writer";
  }
  reader.join();
  EXPECT_EQ(during, before);
}

TEST(SensorClock, ReadersOnOtherThreadsSeeAConsistentOffset) {
  SensorClock c;
  const int64_t delay = 1 * kMs;
  std::atomic<bool> done{false};
  std::atomic<int> bad{0};
  std::thread reader([&] {
    while (!done.load()) {
      if (!c.known()) continue;
      const int64_t o = c.offsetNs();
      if (o != kTrueOffset - delay) bad.fetch_add(1);
    }
  });
  for (int64_t i = 0; i < 200'000; ++i) feed(c, kHost0 + i * 100'000, delay);
  done.store(true);
  reader.join();
  EXPECT_EQ(bad.load(), 0);
}

}  // namespace
}  // namespace liwo::daemon
