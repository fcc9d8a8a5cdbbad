// The pipeline's threads with scripted receivers and estimator (test doubles standing in for the drivers and
// the core estimator): data flow, READY, status reports, IMU overflow accounting, and the watchdog stopping
// exactly while the estimator is stuck.
#include <gtest/gtest.h>

#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <future>
#include <liwo/daemon/pipeline.hpp>
#include <liwo/daemon/threads.hpp>
#include <map>
#include <mutex>
#include <sstream>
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
  c.sync.max_wait_ms = 5;  // the scripted IMU below never covers the scripted sweeps: do not wait long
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

// One sweep [t_end - 100 ms, t_end] committed at once with its packet stamps.
void commitSweep(SweepInlet& in, uint64_t seq, int64_t t_end_ns) {
  SweepSlot* s = in.acquire();
  ASSERT_NE(s, nullptr);
  s->first_packet_ns = monotonicNs() - 1'000'000;
  s->sweep.seq = seq;
  s->sweep.t_begin_ns = t_end_ns - 100'000'000;
  s->sweep.t_end_ns = t_end_ns;
  s->sweep.points.resize(8);
  s->received_ns = monotonicNs();
  in.commit(s);
}

liwo::ImuSample imuAt(int64_t t_ns) {
  liwo::ImuSample s;
  s.t_ns = t_ns;
  return s;
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) out.push_back(f);
  return out;
}

// The outcome column of a latency CSV, one entry per sweep row.
std::vector<std::string> csvOutcomes(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  std::string line;
  std::vector<std::string> outcomes;
  std::getline(in, line);  // header
  while (std::getline(in, line)) outcomes.push_back(splitCsv(line).back());
  return outcomes;
}

// A sweep waits until the IMU covers its end (counted on time), or until sync.max_wait_ms after its last packet
// (counted late); meanwhile the IMU samples still reach the estimator and become poses.
TEST(DaemonPipeline, SweepWaitsForImuCoverageThenTimesOutAsLate) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  Config cfg = lioConfig();
  cfg.sync.max_wait_ms = 60;
  const auto csv = std::filesystem::temp_directory_path() / ("liwo_pipe_" + std::to_string(::getpid()) + ".csv");
  cfg.logging.latency_csv = csv;
  std::promise<void> sweep1_sent, sweep2_sent;
  std::atomic<int64_t> covering_pushed_ns{0};
  std::promise<void> go_sweep2;
  struct Seen {
    uint64_t seq;
    int64_t newest_imu_ns;
    int64_t called_ns;
  };
  std::vector<Seen> sweeps;  // estimator thread only; read after stop()
  int64_t newest_imu = 0;
  size_t imu_only_calls_with_data = 0;
  size_t imu_with_sweeps = 0;
  std::vector<liwo::daemon::OdometryOut> pose_store;
  pose_store.reserve(100000);
  std::atomic<uint64_t> poses_out{0};

  PipelineSlots slots;
  slots.lidar = [&](std::stop_token st, SweepInlet& in) {
    commitSweep(in, 1, 1'000'000'000);
    sweep1_sent.set_value();
    go_sweep2.get_future().wait();
    commitSweep(in, 2, 1'100'000'000);
    sweep2_sent.set_value();
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.imu = [&](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    for (int64_t t = 900'000'000; t < 990'000'000; t += 5'000'000) in.push(imuAt(t));
    sweep1_sent.get_future().wait();
    std::this_thread::sleep_for(20ms);  // the sweep must not be processed before its end is covered
    covering_pushed_ns.store(monotonicNs());
    in.push(imuAt(1'000'000'000));
    in.push(imuAt(1'005'000'000));
    sweep2_sent.get_future().wait();  // sweep 2 (t_end 1.1 s) never gets IMU past 1.005 s: it times out
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    for (const auto& s : in.imu) newest_imu = std::max(newest_imu, s.t_ns);
    EstimatorOutput out;
    out.state = EstimatorState::kTracking;
    if (in.sweep == nullptr) {
      imu_only_calls_with_data += in.imu.empty() ? 0 : 1;
      for (const auto& s : in.imu) {  // one pose per IMU sample, as the estimator stage does
        liwo::daemon::OdometryOut o;
        o.t_ns = s.t_ns;
        pose_store.push_back(o);
      }
      out.poses = std::span<const liwo::daemon::OdometryOut>(pose_store.end() - static_cast<long>(in.imu.size()),
                                                             pose_store.end());
      return out;
    }
    sweeps.push_back({in.sweep->seq, newest_imu, monotonicNs()});
    imu_with_sweeps += in.imu.size();
    liwo::SweepReport r;
    r.preprocess_ns = 1'000'000;
    r.associate_ns = 1'000'000;
    r.solve_ns = 2'000'000;
    r.map_update_ns = 1'000'000;
    r.degeneracy_min_eigenvalue = 12.5;
    std::this_thread::sleep_for(6ms);  // the stage durations above really elapse
    out.report = r;
    liwo::daemon::OdometryOut o;
    o.t_ns = in.sweep->t_end_ns;
    out.odometry = o;
    return out;
  };
  slots.publish = [](const OdometryOut&) { return true; };
  slots.publish_pose = [&](const OdometryOut&) {
    poses_out.fetch_add(1);
    return true;
  };
  std::mutex reports_m;
  std::vector<StatusReport> reports;
  slots.report = [&](const StatusReport& r) {
    std::lock_guard lock(reports_m);
    reports.push_back(r);
  };
  Pipeline p(cfg, slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 500 && p.counters().sweeps_processed.load() < 1; ++i) std::this_thread::sleep_for(2ms);
  ASSERT_EQ(p.counters().sweeps_processed.load(), 1u);
  go_sweep2.set_value();
  for (int i = 0; i < 500 && p.counters().sweeps_processed.load() < 2; ++i) std::this_thread::sleep_for(2ms);
  ASSERT_TRUE(log.waitFor("STATUS=", 3));
  p.stop();

  ASSERT_EQ(sweeps.size(), 2u);
  // Sweep 1: called only once the covering sample had been pushed, and it had been delivered.
  EXPECT_GE(sweeps[0].called_ns, covering_pushed_ns.load());
  EXPECT_GE(sweeps[0].newest_imu_ns, 1'000'000'000);
  // Sweep 2: never covered, processed after the full wait.
  EXPECT_LT(sweeps[1].newest_imu_ns, 1'100'000'000);
  const CountersSnapshot c = p.counters().snapshot();
  EXPECT_EQ(c.late_inputs, 1u);
  EXPECT_EQ(c.sweeps_processed, 2u);
  EXPECT_EQ(c.deadline_misses, 0u);
  EXPECT_GE(imu_only_calls_with_data, 1u);  // IMU reached the estimator between sweeps, not only with them
  EXPECT_EQ(poses_out.load(), pose_store.size());
  EXPECT_EQ(c.poses_published, pose_store.size());
  EXPECT_EQ(pose_store.size() + imu_with_sweeps, 20u);  // every IMU sample reached the estimator once
  EXPECT_GE(pose_store.size(), 18u);                    // those before the covering one came between sweeps

  std::ifstream in(csv);
  std::string header, row1, row2, extra;
  ASSERT_TRUE(std::getline(in, header));
  EXPECT_EQ(header,
            "seq,t_end_ns,points,first_packet_ns,last_packet_ns,assembled_ns,dequeued_ns,inputs_ready_ns,"
            "preprocessed_ns,optimised_ns,map_updated_ns,published_ns,cpu_ns,outcome");
  ASSERT_TRUE(std::getline(in, row1));
  ASSERT_TRUE(std::getline(in, row2));
  EXPECT_FALSE(std::getline(in, extra)) << extra;
  for (const auto& [row, seq, outcome] :
       {std::tuple{row1, "1", "published"}, std::tuple{row2, "2", "late_inputs"}}) {
    const auto f = splitCsv(row);
    ASSERT_EQ(f.size(), 14u) << row;
    EXPECT_EQ(f[0], seq);
    EXPECT_EQ(f[2], "8");
    EXPECT_EQ(f[13], outcome);
    // first_packet <= last_packet <= assembled <= dequeued <= inputs_ready <= ... <= published, none missing.
    int64_t prev = 0;
    for (size_t i = 3; i <= 11; ++i) {
      const int64_t v = std::stoll(f[i]);
      EXPECT_GT(v, 0) << "column " << i << " of " << row;
      EXPECT_GE(v, prev) << "column " << i << " of " << row;
      prev = v;
    }
    EXPECT_EQ(std::stoll(f[8]) - std::stoll(f[7]), 1'000'000);  // preprocessed = inputs_ready + preprocess
    EXPECT_EQ(std::stoll(f[9]) - std::stoll(f[8]), 3'000'000);  // + associate + solve
    EXPECT_EQ(std::stoll(f[10]) - std::stoll(f[9]), 1'000'000);
    EXPECT_GE(std::stoll(f[12]), 0);  // CPU time of a sleeping estimator: small, never negative
  }
  // The late sweep's inputs were ready only after the full wait past its last packet.
  const auto f2 = splitCsv(row2);
  EXPECT_GE(std::stoll(f2[7]) - std::stoll(f2[4]), 60'000'000);
  std::filesystem::remove(csv);

  std::lock_guard lock(reports_m);
  bool stages_seen = false, late_seen = false;
  for (const auto& r : reports) {
    stages_seen |= !r.stages.empty() && r.degeneracy_min_eigenvalue == 12.5;
    late_seen |= r.late_inputs == 1 && r.message.find("without IMU/wheel coverage") != std::string::npos &&
                 r.state == EstimatorState::kDegraded;
  }
  EXPECT_TRUE(stages_seen);
  EXPECT_TRUE(late_seen);
}

// sync.imu_hold_ms: an IMU sample within the hold before the sweep's end covers it (the core holds it over the
// rest); one further back does not, and the sweep waits for the next sample.
TEST(DaemonPipeline, ImuWithinTheHoldCoversTheSweepEnd) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  Config cfg = lioConfig();
  cfg.sync.max_wait_ms = 60;
  cfg.sync.imu_hold_ms = 2.5;
  std::promise<void> sweep1_sent, sweep2_sent;
  std::atomic<int64_t> sweep2_sent_ns{0}, next_imu_pushed_ns{0};
  struct Seen {
    uint64_t seq;
    int64_t newest_imu_ns;
    int64_t called_ns;
  };
  std::vector<Seen> sweeps;
  int64_t newest_imu = 0;
  PipelineSlots slots;
  slots.lidar = [&](std::stop_token st, SweepInlet& in) {
    sweep1_sent.get_future().wait();  // the IMU goes first
    commitSweep(in, 1, 1'000'000'000);
    std::this_thread::sleep_for(30ms);
    commitSweep(in, 2, 1'100'000'000);
    sweep2_sent_ns.store(monotonicNs());
    sweep2_sent.set_value();
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.imu = [&](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    // Up to 1 ms before sweep 1's end (inside the hold), then to 3 ms before sweep 2's end (outside it).
    for (int64_t t = 900'000'000; t < 999'000'000; t += 3'000'000) in.push(imuAt(t));
    in.push(imuAt(999'000'000));
    sweep1_sent.set_value();
    std::this_thread::sleep_for(10ms);
    for (int64_t t = 1'002'000'000; t <= 1'097'000'000; t += 5'000'000) in.push(imuAt(t));
    sweep2_sent.get_future().wait();
    std::this_thread::sleep_for(20ms);  // sweep 2 must wait for this one
    next_imu_pushed_ns.store(monotonicNs());
    in.push(imuAt(1'102'000'000));
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    for (const auto& s : in.imu) newest_imu = std::max(newest_imu, s.t_ns);
    EstimatorOutput out;
    out.state = EstimatorState::kTracking;
    if (in.sweep == nullptr) return out;
    sweeps.push_back({in.sweep->seq, newest_imu, monotonicNs()});
    out.report = liwo::SweepReport{};
    liwo::daemon::OdometryOut o;
    o.t_ns = in.sweep->t_end_ns;
    out.odometry = o;
    return out;
  };
  slots.publish = [](const OdometryOut&) { return true; };
  slots.publish_pose = [](const OdometryOut&) { return true; };
  slots.report = [](const StatusReport&) {};
  Pipeline p(cfg, slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 1000 && p.counters().sweeps_processed.load() < 2; ++i) std::this_thread::sleep_for(2ms);
  p.stop();
  ASSERT_EQ(sweeps.size(), 2u);
  // Sweep 1: its newest IMU sample was 1 ms before its end: on time, before any later sample existed.
  EXPECT_EQ(sweeps[0].newest_imu_ns, 999'000'000);
  // Sweep 2: 3 ms short is outside the hold: called only after the next sample came, and not late.
  EXPECT_GE(sweeps[1].called_ns, next_imu_pushed_ns.load());
  EXPECT_EQ(sweeps[1].newest_imu_ns, 1'102'000'000);
  EXPECT_EQ(p.counters().snapshot().late_inputs, 0u);
}

// A sweep that no next packet ended (the LiDAR fell silent; the receiver flushed it ~200 ms after its last
// packet) is timed from its assembly: outcome ended_by_silence, no deadline miss. The same stamps without the
// flag are a miss.
TEST(DaemonPipeline, SweepEndedBySilenceIsTimedFromItsAssembly) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  Config cfg = liwo::daemon::Config{};
  cfg.mode = Mode::kLidar;
  cfg.deadline_ms = 100;
  const auto csv = std::filesystem::temp_directory_path() / ("liwo_sil_" + std::to_string(::getpid()) + ".csv");
  cfg.logging.latency_csv = csv;
  PipelineSlots slots;
  slots.lidar = [&](std::stop_token st, SweepInlet& in) {
    for (uint64_t k = 1; k <= 2; ++k) {
      SweepSlot* s = in.acquire();
      ASSERT_NE(s, nullptr);
      s->sweep.seq = k;
      s->sweep.t_begin_ns = static_cast<int64_t>(k) * 100'000'000;
      s->sweep.t_end_ns = s->sweep.t_begin_ns + 100'000'000;
      s->sweep.points.resize(8);
      s->first_packet_ns = monotonicNs() - 300'000'000;
      s->received_ns = monotonicNs() - 200'000'000;  // its last packet, 200 ms before the flush
      s->ended_by_silence = k == 1;
      in.commit(s);
      std::this_thread::sleep_for(5ms);
    }
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  slots.estimator = [&](const EstimatorInput& in) {
    EstimatorOutput out;
    if (in.sweep == nullptr) return out;
    out.report = liwo::SweepReport{};
    out.odometry = liwo::daemon::OdometryOut{};
    return out;
  };
  slots.publish = [](const OdometryOut&) { return true; };
  slots.report = [](const StatusReport&) {};
  Pipeline p(cfg, slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 500 && p.counters().sweeps_processed.load() < 2; ++i) std::this_thread::sleep_for(2ms);
  p.stop();
  EXPECT_EQ(p.counters().deadline_misses.load(), 1u);
  const std::vector<std::string> outcomes = csvOutcomes(csv);
  EXPECT_EQ(outcomes, (std::vector<std::string>{"ended_by_silence", "deadline_miss"}));
  std::filesystem::remove(csv);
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
  std::mutex reports_m;
  std::vector<StatusReport> reports;
  slots.report = [&](const StatusReport& r) {
    std::lock_guard lock(reports_m);
    reports.push_back(r);
  };
  Pipeline p(cfg, slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 500 && p.counters().sweeps_processed.load() < 3; ++i) std::this_thread::sleep_for(2ms);
  ASSERT_TRUE(log.waitFor("STATUS=", 2));
  p.stop();
  EXPECT_EQ(p.counters().sweeps_rejected.load(), 1u);
  const std::vector<std::string> outcomes = csvOutcomes(csv);
  EXPECT_EQ(outcomes, (std::vector<std::string>{"published", "rejected:too_few_points", "published"}));
  std::filesystem::remove(csv);
  std::lock_guard lock(reports_m);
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
  std::mutex reports_m;
  std::vector<StatusReport> reports;
  slots.report = [&](const StatusReport& r) {
    std::lock_guard lock(reports_m);
    reports.push_back(r);
  };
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
  std::lock_guard lock(reports_m);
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

// Issue #17: IMU-only calls learn whether LiDAR packets still arrive (a missing sweep is then late, not a gap):
// not known before the first packet, small while packets come, growing once they stop. Margins of 100s of ms.
TEST(DaemonPipeline, EstimatorIsToldHowLongTheLidarHasBeenSilent) {
  NotifyLog log;
  Notifier n([&](std::string_view s) { log.add(s); }, 0);
  std::atomic<int64_t> packets_from_ns{0}, packets_until_ns{0};
  std::promise<void> imu_started;
  PipelineSlots slots;
  slots.imu = [&](std::stop_token st, SampleInlet<liwo::ImuSample>& in) {
    int64_t t = 0;
    imu_started.set_value();
    while (!st.stop_requested()) {
      in.push(imuAt(t += 2'000'000));
      std::this_thread::sleep_for(2ms);
    }
  };
  slots.lidar = [&](std::stop_token st, SweepInlet& in) {
    imu_started.get_future().wait();
    std::this_thread::sleep_for(100ms);  // IMU only: no packet yet
    packets_from_ns.store(monotonicNs());
    const int64_t until = monotonicNs() + 300'000'000;
    while (monotonicNs() < until && !st.stop_requested()) {
      in.packet(true);  // packets, no complete sweep (one long sweep being filled)
      std::this_thread::sleep_for(1ms);
    }
    packets_until_ns.store(monotonicNs());
    while (!st.stop_requested()) std::this_thread::sleep_for(1ms);
  };
  struct Call {
    int64_t at_ns, lidar_silent_ns;
  };
  std::vector<Call> calls;  // estimator thread only; read after stop()
  calls.reserve(100000);
  slots.estimator = [&](const EstimatorInput& in) {
    if (in.sweep == nullptr && !in.imu.empty()) calls.push_back({monotonicNs(), in.lidar_silent_ns});
    return EstimatorOutput{};
  };
  slots.publish = [](const OdometryOut&) { return true; };
  Pipeline p(lioConfig(), slots, n, smallOptions());
  ASSERT_TRUE(p.start());
  for (int i = 0; i < 500 && packets_until_ns.load() == 0; ++i) std::this_thread::sleep_for(5ms);
  ASSERT_NE(packets_until_ns.load(), 0);
  std::this_thread::sleep_for(900ms);
  p.stop();
  const int64_t from = packets_from_ns.load(), until = packets_until_ns.load();
  size_t before = 0, during = 0, after = 0;
  for (const Call& c : calls) {
    if (c.at_ns < from) {
      ++before;
      EXPECT_EQ(c.lidar_silent_ns, INT64_MAX) << "no packet yet";
    } else if (c.at_ns > from + 100'000'000 && c.at_ns < until) {
      ++during;
      EXPECT_LT(c.lidar_silent_ns, 200'000'000) << "packets arriving";
    } else if (c.at_ns > until + 600'000'000) {
      ++after;
      EXPECT_GE(c.lidar_silent_ns, 200'000'000) << "no packet for 600 ms";
      EXPECT_LE(c.lidar_silent_ns, c.at_ns - until + 100'000'000);
    }
  }
  EXPECT_GT(before, 0u);
  EXPECT_GT(during, 0u);
  EXPECT_GT(after, 0u);
}

}  // namespace
