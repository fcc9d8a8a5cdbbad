// The pipeline's threads with scripted receivers and estimator (test doubles standing in for the drivers and
// the core estimator): slots, READY, status reports, IMU overflow accounting, the watchdog stopping exactly while
// the estimator or the publisher is stuck, and how refused sweeps are counted. Timing of the inputs (IMU
// coverage, LiDAR silence): daemon_pipeline_sync_test.cpp.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <future>
#include <liwo/daemon/pipeline.hpp>
#include <liwo/daemon/threads.hpp>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "daemon_pipeline_support.hpp"

namespace {

using namespace liwo::daemon;
using namespace liwo::daemon::pipeline_test;
using namespace std::chrono_literals;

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
  ReportLog report_log;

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
  slots.report = report_log.slot();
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
  const std::vector<StatusReport> reports = report_log.all();
  ASSERT_FALSE(reports.empty());
  const StatusReport& last = reports.back();
  EXPECT_LE(last.sweeps_processed + last.sweeps_dropped, c.sweeps_received);
  ASSERT_EQ(last.sensors.size(), 2u);
  EXPECT_EQ(last.sensors[0].name, "lidar");
  EXPECT_EQ(last.sensors[1].name, "imu");
  EXPECT_EQ(last.sensors[1].received, static_cast<uint64_t>(kImu));
  bool some_latency = false;
  for (const auto& r : reports)
    some_latency |= r.latency_max_ms > 0.0 && r.last.published_ns >= r.last.last_packet_ns;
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

// A publisher stuck in a DDS write means no odometry leaves the daemon even though the estimator turns: the
// keep-alives stop once the publisher has not turned for publisher_stall_ns, and resume when it does again.
TEST(DaemonPipeline, WatchdogStopsWhileThePublisherIsStuck) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 10'000'000);  // ping every 5 ms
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
  slots.estimator = [](const EstimatorInput& in) {
    EstimatorOutput out;
    if (in.sweep != nullptr) {
      OdometryOut o;
      o.t_ns = in.sweep->t_end_ns;
      out.odometry = o;
    }
    return out;
  };
  slots.publish = [&](const OdometryOut&) {
    if (armed.load() && !stuck_once.exchange(true)) {
      entered.set_value();
      release_f.wait();  // the stuck DDS write
    }
    return true;
  };
  PipelineOptions opt = smallOptions();
  opt.publisher_stall_ns = 100'000'000;
  Pipeline p(lioConfig(), slots, n, opt);
  ASSERT_TRUE(p.start());
  EXPECT_TRUE(log.waitFor("WATCHDOG=1", 2));
  armed.store(true);
  entered.get_future().wait();
  std::this_thread::sleep_for(150ms);  // past the stall limit
  const size_t pings_when_stalled = log.count("WATCHDOG=1");
  std::this_thread::sleep_for(200ms);  // 40 ping periods
  EXPECT_EQ(log.count("WATCHDOG=1"), pings_when_stalled) << "watchdog fed while the publisher was stuck";
  release.set_value();
  EXPECT_TRUE(log.waitFor("WATCHDOG=1", pings_when_stalled + 2)) << "watchdog not fed again after recovery";
  p.stop();
  EXPECT_GT(p.counters().snapshot().sweeps_processed, 0u);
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
  ReportLog report_log;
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
  slots.report = report_log.slot();
  Pipeline p(lioConfig(), slots, n, opt);
  ASSERT_TRUE(p.start());
  flooded.get_future().wait();
  release.set_value();
  const size_t before = log.count("STATUS=");
  ASSERT_TRUE(log.waitFor("STATUS=", before + 2));
  p.stop();
  EXPECT_EQ(refused.load(), 10);
  EXPECT_EQ(p.counters().imu_overflows.load(), 10u);
  const std::vector<StatusReport> reports = report_log.all();
  bool flagged = false;
  for (const auto& r : reports)
    flagged |= r.imu_overflows == 10 && r.state == EstimatorState::kDegraded &&
               r.message.find("input queue overflow") != std::string::npos;
  EXPECT_TRUE(flagged) << "no report flagged the overflow as degraded";
}

TEST(DaemonPipeline, RejectedSweepsAreCountedByReasonWithTheirOutcome) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  Config cfg = liwo::daemon::Config{};
  cfg.mode = Mode::kLidar;  // no coverage to wait for
  const auto csv = std::filesystem::temp_directory_path() / ("liwo_rej_" + std::to_string(::getpid()) + ".csv");
  cfg.logging.latency_csv = csv;
  PipelineSlots slots;
  slots.lidar = [&](std::stop_token st, SweepInlet& in) {
    for (uint64_t k = 1; k <= 3; ++k) {
      commitSweep(in, k, static_cast<int64_t>(k) * 100'000'000);
      std::this_thread::sleep_for(5ms);
    }
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    EstimatorOutput out;
    if (in.sweep == nullptr) return out;
    if (in.sweep->seq == 2) {
      out.reject_reason = liwo::SweepRejectReason::kTooFewPoints;
      out.report = liwo::SweepReport{};
      return out;
    }
    out.odometry = liwo::daemon::OdometryOut{};
    return out;
  };
  slots.publish = [](const OdometryOut&) { return true; };
  ReportLog report_log;
  slots.report = report_log.slot();
  Pipeline p(cfg, slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 500 && p.counters().sweeps_processed.load() < 3; ++i) std::this_thread::sleep_for(2ms);
  ASSERT_TRUE(log.waitFor("STATUS=", 2));
  p.stop();
  EXPECT_EQ(p.counters().sweeps_rejected.load(), 1u);
  const std::vector<std::string> outcomes = csvOutcomes(csv);
  EXPECT_EQ(outcomes, (std::vector<std::string>{"published", "rejected:too_few_points", "published"}));
  std::filesystem::remove(csv);
  const std::vector<StatusReport> reports = report_log.all();
  ASSERT_FALSE(reports.empty());
  const StatusReport& last = reports.back();
  EXPECT_EQ(last.sweeps_rejected, 1u);
  ASSERT_EQ(last.rejections.size(), 1u);
  EXPECT_EQ(last.rejections[0].reason, "too_few_points");
  EXPECT_EQ(last.rejections[0].count, 1u);
}

// Issue #17: a sweep that finds no free buffer is received and dropped, so received = processed + dropped.
TEST(DaemonPipeline, SweepWithoutABufferIsCountedReceivedAndDropped) {
  Counters counters;
  SweepChannel channel(1, 1, 16, counters.sweeps_dropped);  // 1 waiting + 1 filling + 1 processing
  SweepInlet inlet(channel, counters);
  std::vector<SweepSlot*> held;
  for (int i = 0; i < 3; ++i) held.push_back(inlet.acquire());
  for (SweepSlot* s : held) ASSERT_NE(s, nullptr);
  EXPECT_EQ(inlet.acquire(), nullptr);
  EXPECT_EQ(counters.sweeps_received.load(), 1u);
  EXPECT_EQ(counters.sweeps_dropped.load(), 1u);
}

// Issue #17: every refusal has its reason, decided and counted once, the same in the CSV, the counters and the
// status's rejections; a failed DDS write is no publication; dead-reckoned odometry is counted apart from sweeps.
TEST(DaemonPipeline, EveryRefusalIsSaidAndCountedAlikeInCsvCountersAndStatus) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  Config cfg = lioConfig();
  const auto csv = std::filesystem::temp_directory_path() / ("liwo_acc_" + std::to_string(::getpid()) + ".csv");
  cfg.logging.latency_csv = csv;
  std::promise<void> imu_seen;
  std::atomic<bool> imu_seen_set{false};
  std::atomic<uint64_t> sweeps_taken{0};
  PipelineSlots slots;
  slots.imu = [&](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    in.push(imuAt(10'000'000'000));  // covers every sweep below
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.lidar = [&](std::stop_token st, SweepInlet& in) {
    imu_seen.get_future().wait();  // the IMU-only call (dead reckoning) comes first
    for (uint64_t k = 1; k <= 6 && !st.stop_requested(); ++k) {
      // One sweep at a time: none is dropped (drop-oldest), however slow the estimator thread.
      while (sweeps_taken.load() + 1 < k && !st.stop_requested()) std::this_thread::sleep_for(1ms);
      commitSweep(in, k, static_cast<int64_t>(k) * 100'000'000);
    }
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    EstimatorOutput out;
    out.state = EstimatorState::kTracking;
    if (in.sweep == nullptr) {
      if (!in.imu.empty() && !imu_seen_set.exchange(true)) {
        liwo::daemon::OdometryOut o;  // dead-reckoned: no sweep, no CSV row
        o.t_ns = 50'000'000;
        out.odometry = o;
        imu_seen.set_value();
      }
      return out;
    }
    sweeps_taken.fetch_add(1);
    out.report = liwo::SweepReport{};
    liwo::daemon::OdometryOut o;
    o.t_ns = in.sweep->t_end_ns;
    switch (in.sweep->seq) {
      case 2:
        out.withheld = SweepWithheld::kBehindDeadReckoning;
        break;
      case 3:  // accepted, nothing to publish, no reason given
        break;
      case 5:
        out.reject_reason = liwo::SweepRejectReason::kSolverFailure;
        break;
      default:  // 1, 4 (its write fails), 6
        out.odometry = o;
    }
    return out;
  };
  std::atomic<uint64_t> written{0};
  slots.publish = [&](const OdometryOut& o) {
    if (o.t_ns == 400'000'000) return false;  // the DDS write of sweep 4 fails
    written.fetch_add(1);
    return true;
  };
  ReportLog report_log;
  slots.report = report_log.slot();
  Pipeline p(cfg, slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 5000 && p.counters().sweeps_processed.load() < 6; ++i) std::this_thread::sleep_for(2ms);
  const size_t before = log.count("STATUS=");
  ASSERT_TRUE(log.waitFor("STATUS=", before + 2));  // a report made after the last sweep
  p.stop();

  const std::vector<std::string> outcomes = csvOutcomes(csv);
  std::filesystem::remove(csv);
  EXPECT_EQ(outcomes,
            (std::vector<std::string>{"published", "rejected:behind_dead_reckoning", "rejected:no_odometry",
                                      "rejected:publish_failed", "rejected:solver_failure", "published"}));
  const CountersSnapshot c = p.counters().snapshot();
  EXPECT_EQ(c.sweeps_processed, 6u);
  EXPECT_EQ(c.sweeps_rejected, 4u);
  EXPECT_EQ(c.odometry_published, 2u);      // the CSV's published rows
  EXPECT_EQ(c.gap_odometry_published, 1u);  // the dead-reckoned one
  EXPECT_EQ(c.odometry_published + c.gap_odometry_published, written.load());
  EXPECT_EQ(c.publish_errors, 1u);
  const std::vector<StatusReport> reports = report_log.all();
  ASSERT_FALSE(reports.empty());
  const StatusReport& last = reports.back();
  EXPECT_EQ(last.sweeps_processed, 6u);
  EXPECT_EQ(last.sweeps_rejected, 4u);
  std::map<std::string, uint64_t> by_reason;
  for (const auto& rc : last.rejections) by_reason[rc.reason] += rc.count;
  EXPECT_EQ(by_reason,
            (std::map<std::string, uint64_t>{
                {"behind_dead_reckoning", 1}, {"no_odometry", 1}, {"publish_failed", 1}, {"solver_failure", 1}}));
}

}  // namespace
