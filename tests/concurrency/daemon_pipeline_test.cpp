// The pipeline's threads with scripted receivers and estimator (test doubles standing in for the drivers and
// the core estimator): data flow, READY, status reports, IMU overflow accounting, and the watchdog stopping
// exactly while the estimator is stuck.
#include <gtest/gtest.h>

#include <condition_variable>
#include <future>
#include <liwo/daemon/pipeline.hpp>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace liwo::daemon;
using namespace std::chrono_literals;

// Collects sd_notify lines from the estimator thread.
struct NotifyLog {
  std::mutex m;
  std::condition_variable cv;
  std::vector<std::string> lines;
  void add(std::string_view s) {
    {
      std::lock_guard lock(m);
      lines.emplace_back(s);
    }
    cv.notify_all();
  }
  size_t count(std::string_view prefix) {
    std::lock_guard lock(m);
    size_t n = 0;
    for (const auto& l : lines) n += l.rfind(prefix, 0) == 0 ? 1 : 0;
    return n;
  }
  bool waitFor(std::string_view prefix, size_t at_least, std::chrono::seconds timeout = 10s) {
    std::unique_lock lock(m);
    return cv.wait_for(lock, timeout, [&] {
      size_t n = 0;
      for (const auto& l : lines) n += l.rfind(prefix, 0) == 0 ? 1 : 0;
      return n >= at_least;
    });
  }
};

Config lioConfig() {
  Config c;
  c.mode = Mode::kLio;
  c.imu.enabled = true;
  c.lidar.slices = 1;
  return c;
}

PipelineOptions smallOptions() {
  PipelineOptions o;
  o.sweep_points_reserve = 16;
  o.report_period_ns = 50'000'000;
  o.wait_timeout_ns = 2'000'000;
  return o;
}

// Commits `n` sweeps with increasing seq, then idles until stopped.
auto lidarScript(uint64_t n) {
  return [n](std::stop_token st, SweepInlet& in) {
    for (uint64_t seq = 1; seq <= n && !st.stop_requested(); ++seq) {
      in.packet(true);
      if (SweepSlot* s = in.acquire()) {
        s->sweep.seq = seq;
        s->sweep.t_begin_ns = static_cast<int64_t>(seq) * 100'000'000;
        s->sweep.t_end_ns = s->sweep.t_begin_ns + 100'000'000;
        s->sweep.points.resize(4);
        in.commit(s);
      }
      std::this_thread::sleep_for(1ms);
    }
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
}

TEST(DaemonPipeline, NamesMissingSlotsAndRefusesToStart) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  Config c = lioConfig();
  c.mode = Mode::kLiwo;
  Pipeline p(c, PipelineSlots{}, n, smallOptions());
  EXPECT_EQ(p.missingSlots(), (std::vector<std::string>{"lidar receiver", "imu receiver", "wheel (CAN) receiver",
                                                        "estimator", "publisher"}));
  EXPECT_FALSE(p.start());
  EXPECT_EQ(log.count(""), 0u);
}

TEST(DaemonPipeline, DeliversEveryImuSampleInOrderAndReportsReady) {
  constexpr int64_t kImu = 3000;
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  std::vector<int64_t> imu_seen;  // estimator thread only, read after stop()
  std::atomic<size_t> imu_count{0};
  uint64_t sweeps_seen = 0;
  std::atomic<uint64_t> published{0};
  std::mutex reports_m;
  std::vector<StatusReport> reports;

  PipelineSlots slots;
  slots.lidar = lidarScript(1'000'000);  // sweeps until stopped
  slots.imu = [](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    liwo::ImuSample s;
    for (int64_t i = 0; i < kImu && !st.stop_requested(); ++i) {
      s.t_ns = i;
      ASSERT_TRUE(in.push(s));
      if (i % 100 == 0) std::this_thread::sleep_for(1ms);
    }
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    for (const auto& s : in.imu) imu_seen.push_back(s.t_ns);
    imu_count.fetch_add(in.imu.size());
    EstimatorOutput out;
    if (in.sweep != nullptr) {
      ++sweeps_seen;
      out.state = EstimatorState::kTracking;
      OdometryOut o;
      o.t_ns = in.sweep->t_end_ns;
      out.odometry = o;
    }
    return out;
  };
  slots.publish = [&](const OdometryOut&) {
    published.fetch_add(1);
    return true;
  };
  slots.report = [&](const StatusReport& r) {
    std::lock_guard lock(reports_m);
    reports.push_back(r);
  };
  Pipeline p(lioConfig(), slots, n, smallOptions());
  ASSERT_TRUE(p.missingSlots().empty());
  ASSERT_TRUE(p.start());
  ASSERT_TRUE(log.waitFor("READY=1", 1));
  // IMU samples reach the estimator with the next sweep; wait until all of them did.
  for (int i = 0; i < 1000 && imu_count.load() < static_cast<size_t>(kImu); ++i) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(log.waitFor("STATUS=", 3));
  p.stop();

  EXPECT_TRUE(p.ready());
  EXPECT_EQ(log.count("READY=1"), 1u);
  ASSERT_EQ(imu_seen.size(), static_cast<size_t>(kImu));
  for (int64_t i = 0; i < kImu; ++i) ASSERT_EQ(imu_seen[i], i);
  const CountersSnapshot c = p.counters().snapshot();
  EXPECT_EQ(c.imu_overflows, 0u);
  EXPECT_GT(c.sweeps_processed, 0u);
  EXPECT_EQ(c.sweeps_processed, sweeps_seen);
  EXPECT_EQ(published.load(), sweeps_seen);
  EXPECT_GE(c.lidar_packets, c.sweeps_received);
  std::lock_guard lock(reports_m);
  ASSERT_FALSE(reports.empty());
  const StatusReport& last = reports.back();
  EXPECT_LE(last.sweeps_processed + last.sweeps_dropped, c.sweeps_received);
  ASSERT_EQ(last.sensors.size(), 2u);
  EXPECT_EQ(last.sensors[0].name, "lidar");
  EXPECT_EQ(last.sensors[1].name, "imu");
  EXPECT_EQ(last.sensors[1].received, static_cast<uint64_t>(kImu));
  bool some_latency = false;
  for (const auto& r : reports)
    some_latency |= r.latency_max_ms > 0.0 && r.last.published_ns >= r.last.received_ns;
  EXPECT_TRUE(some_latency);
}

TEST(DaemonPipeline, WatchdogStopsExactlyWhileTheEstimatorIsStuck) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 10'000'000);  // WatchdogSec=10ms: ping every 5 ms
  std::promise<void> entered;
  std::promise<void> release;
  std::shared_future<void> release_f = release.get_future().share();
  std::atomic<bool> armed{false};
  std::atomic<bool> stuck_once{false};
  PipelineSlots slots;
  slots.lidar = lidarScript(1'000'000);
  slots.imu = [](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    liwo::ImuSample s;
    in.push(s);
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    if (in.sweep != nullptr && armed.load() && !stuck_once.exchange(true)) {
      entered.set_value();
      release_f.wait();  // the stuck estimator
    }
    return EstimatorOutput{};
  };
  slots.publish = [](const OdometryOut&) { return true; };
  Pipeline p(lioConfig(), slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  const bool fed = log.waitFor("WATCHDOG=1", 2);  // fed while healthy
  armed.store(true);
  entered.get_future().wait();
  EXPECT_TRUE(fed);
  const size_t pings_when_stuck = log.count("WATCHDOG=1");
  std::this_thread::sleep_for(200ms);  // 40 ping periods
  EXPECT_EQ(log.count("WATCHDOG=1"), pings_when_stuck) << "watchdog fed while the estimator was stuck";
  release.set_value();
  EXPECT_TRUE(log.waitFor("WATCHDOG=1", pings_when_stuck + 2)) << "watchdog not fed again after recovery";
  p.stop();
}

TEST(DaemonPipeline, ImuOverflowIsCountedAndReportedNotSilent) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  PipelineOptions opt = smallOptions();
  opt.imu_capacity = 64;
  std::promise<void> entered;
  std::promise<void> release;
  std::shared_future<void> release_f = release.get_future().share();
  std::atomic<bool> stuck_once{false};
  std::atomic<int> refused{0};
  std::promise<void> flooded;
  std::mutex reports_m;
  std::vector<StatusReport> reports;
  PipelineSlots slots;
  slots.lidar = lidarScript(1);
  slots.imu = [&](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    entered.get_future().wait();  // flood only while the estimator is stuck
    liwo::ImuSample s;
    for (int i = 0; i < 64 + 10; ++i) {
      s.t_ns = i;
      if (!in.push(s)) refused.fetch_add(1);
    }
    flooded.set_value();
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    if (in.sweep != nullptr && !stuck_once.exchange(true)) {
      entered.set_value();
      release_f.wait();
    }
    EstimatorOutput out;
    out.state = EstimatorState::kTracking;
    return out;
  };
  slots.publish = [](const OdometryOut&) { return true; };
  slots.report = [&](const StatusReport& r) {
    std::lock_guard lock(reports_m);
    reports.push_back(r);
  };
  Pipeline p(lioConfig(), slots, n, opt);
  ASSERT_TRUE(p.start());
  flooded.get_future().wait();
  release.set_value();
  const size_t before = log.count("STATUS=");
  ASSERT_TRUE(log.waitFor("STATUS=", before + 2));
  p.stop();
  EXPECT_EQ(refused.load(), 10);
  EXPECT_EQ(p.counters().imu_overflows.load(), 10u);
  std::lock_guard lock(reports_m);
  bool flagged = false;
  for (const auto& r : reports)
    flagged |= r.imu_overflows == 10 && r.state == EstimatorState::kDegraded &&
               r.message.find("input queue overflow") != std::string::npos;
  EXPECT_TRUE(flagged) << "no report flagged the overflow as degraded";
}

}  // namespace
