// liwod end to end on this host (issue #6's integration test, issue #7's host half): a 60 s simulated drive,
// `liwo-replay --print-config` edited to mode lio, liwod as its own process, `liwo-replay --only lidar,imu` at 1x
// over loopback UDP, odometry taken over DDS in this process. Checks: an odometry message for every sweep after
// a few counted initialisation rejections, the same sweeps in liwod's latency CSV, status report and counters at
// stop (exactly, under any load: issue #17), ATE against the simulator's ground truth, and a clean exit within
// 1 s of SIGTERM. Quality is judged by how starved liwod was (measured: dropped sweeps, its threads' wait for a
// CPU), never by timing alone. The CAN (liwo mode) chain is tests/vm/liwod_e2e_test.cpp.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <regex>
#include <string>

#include "../vm/liwod_e2e_harness.hpp"

namespace {

using namespace liwo::e2e;

// Measured on the 2-core dev host (release, load ~15 from parallel builds): ATE 0.0063 m here, 0.0059 m through
// scripts/e2e, 0.0058 m for liwo-run on the same recording. The bound leaves room for scheduling, not for a
// broken chain (a wrong clock, extrinsic or dropped IMU gives metres).
constexpr double kAteBoundM = 0.05;
// The estimator's initialisation (gravity alignment, first map) refuses the first sweeps; liwo-run refuses 9.
constexpr size_t kMaxInitialRejections = 15;
constexpr double kDurationS = 60.0;  // issue #7: at least 60 s at 1x
// A starved host (CI under deliberate load, issue #17) drops sweeps, so the estimator bridges longer motions and
// misses deadlines: then only a bound a broken chain cannot meet (metres) is judged.
constexpr double kStarvedAteBoundM = 0.5;
// liwod is starved when one of its pipeline threads waited for a CPU for more than this share of the drive (the
// estimator wakes every millisecond: tens of microseconds per wake-up would add up to about 1 %, estimated).
constexpr double kStarvedWaitShare = 0.05;

// `name value` pairs of the last log line starting at `prefix` (liwod's "counters: " line at stop).
std::map<std::string, uint64_t> numbersAfter(const std::string& log, const std::string& prefix) {
  std::map<std::string, uint64_t> out;
  const size_t at = log.rfind(prefix);
  if (at == std::string::npos) return out;
  const size_t end = log.find('\n', at);
  const std::string line = log.substr(at + prefix.size(), end == std::string::npos ? std::string::npos : end - at);
  static const std::regex kv(R"(([a-z_]+) ([0-9]+))");
  for (auto it = std::sregex_iterator(line.begin(), line.end(), kv); it != std::sregex_iterator(); ++it)
    out[(*it)[1]] = std::stoull((*it)[2]);
  return out;
}

// liwod's "cpu: <thread> ran R ms, waited W ms for a CPU (N times scheduled)" lines at stop: thread -> {W, N}.
struct CpuWait {
  double wait_ms = 0.0;
  uint64_t scheduled = 0;
};
std::map<std::string, CpuWait> cpuWaits(const std::string& log) {
  std::map<std::string, CpuWait> out;
  static const std::regex line(R"(cpu: ([a-z_]+) ran ([0-9]+) ms, waited ([0-9]+) ms for a CPU \(([0-9]+) times)");
  for (auto it = std::sregex_iterator(log.begin(), log.end(), line); it != std::sregex_iterator(); ++it)
    out[(*it)[1]] = {std::stod((*it)[3]), std::stoull((*it)[4])};
  return out;
}

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif

class DaemonE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("liwo_e2e_" + std::to_string(getpid()));
    fs::remove_all(work_);
    fs::create_directories(work_);
  }
  void TearDown() override {
    if (!HasFailure())
      fs::remove_all(work_);
    else
      std::printf("kept %s for inspection\n", work_.c_str());
  }
  fs::path work_;
};

TEST_F(DaemonE2eTest, LioOverLoopbackPublishesEverySweepAccurately) {
  const fs::path rec = work_ / "sim";
  runOk({program("liwo-sim").string(), "--scene", "urban_loop", "--seed", "1", "--duration",
         std::to_string(kDurationS), "--out", rec.string()},
        work_ / "sim.log", std::chrono::seconds(300));

  ChainOptions o;
  o.work = work_ / "run";
  o.recording = rec;
  // Ports and DDS domain per process: parallel ctest jobs and other build trees on this host never meet.
  // Offsets are multiples of 250 so the ports never land on a DDS domain's ports (7400 + 250 d + 0..30).
  o.port_offset = 250 * (20 + static_cast<int>(getpid() % 150));
  o.daemon.mode = "lio";
  // 1..99: apart from the 100..199 the other DDS tests (daemon_dds_test, daemon_liwod_test) draw from, which
  // ctest -j runs beside this one; a shared domain lets one test's odometry reach the other's subscriber.
  o.daemon.domain = 1 + static_cast<int>(getpid() % 99);
  if (kSanitized)  // ASan/TSan liwod is 3-10x slower: a lighter map search keeps 1x real time without drops
    o.daemon.estimator_yaml = "preprocess: {max_keypoints: 400}\n";
  o.replay_args = {"--only", "lidar,imu", "--rate", "1"};
  const ChainResult r = runChain(o);
  const std::string logs = tail(r.liwod_log) + tail(r.replay_log);

  // Clean shutdown within 1 s of SIGTERM (issue #6).
  ASSERT_TRUE(r.liwod_status.has_value()) << "liwod ignored SIGTERM for 10 s\n" << logs;
  EXPECT_TRUE(WIFEXITED(*r.liwod_status) && WEXITSTATUS(*r.liwod_status) == 0)
      << describeStatus(r.liwod_status) << "\n"
      << logs;
  EXPECT_LT(r.stop_s, 1.0) << "SIGTERM -> exit took " << r.stop_s << " s";

  // liwod's own count at stop, and how long its threads waited for a CPU (the host's share of any trouble).
  const std::string liwod_log = readText(r.liwod_log);
  const std::map<std::string, uint64_t> c = numbersAfter(liwod_log, "counters: ");
  ASSERT_FALSE(c.empty()) << "no counters line at stop\n" << logs;
  const auto counter = [&c](const char* name) {
    const auto it = c.find(name);
    return it == c.end() ? ~uint64_t{0} : it->second;
  };
  double max_wait_ms = 0.0;
  std::string waits;
  for (const auto& [thread, w] : cpuWaits(liwod_log)) {
    max_wait_ms = std::max(max_wait_ms, w.wait_ms);
    waits += " " + thread + " " + std::to_string(static_cast<int>(w.wait_ms)) + "/" + std::to_string(w.scheduled);
  }
  const bool starved = counter("sweeps_dropped") > 0 || max_wait_ms > kStarvedWaitShare * kDurationS * 1e3;

  // Every sweep of the drive is in the CSV: 10 Hz for the whole drive, the last partial one may be missing.
  ASSERT_GE(r.rows.size(), static_cast<size_t>(kDurationS * 10) / 2) << "most sweeps never reached the estimator\n"
                                                                     << logs;
  EXPECT_LE(r.rows.size(), static_cast<size_t>(kDurationS * 10) + 1);
  size_t first_published = r.rows.size(), published = 0, rejected = 0, misses = 0;
  std::map<std::string, uint64_t> rejected_by_reason, refused_after_tracking;
  std::vector<double> e2e_ms;
  for (size_t i = 0; i < r.rows.size(); ++i) {
    const LatencyRow& row = r.rows[i];
    if (i > 0) {
      EXPECT_GT(row.seq, r.rows[i - 1].seq) << "CSV rows out of order at " << i;
    }
    if (row.published()) {
      first_published = std::min(first_published, i);
      ++published;
      misses += row.outcome == "deadline_miss";
      e2e_ms.push_back(row.endToEndMs());
      EXPECT_GT(row.published_ns, row.last_packet_ns) << "seq " << row.seq;
    } else {
      ASSERT_EQ(row.outcome.rfind("rejected:", 0), 0u) << "seq " << row.seq << " outcome '" << row.outcome << "'";
      ++rejected;
      ++rejected_by_reason[row.outcome.substr(9)];
      if (i > first_published) ++refused_after_tracking[row.outcome.substr(9)];
    }
  }
  EXPECT_LE(first_published, kMaxInitialRejections) << "initialisation refused " << first_published << " sweeps";
  EXPECT_EQ(published + rejected, r.rows.size());

  // The accounting agrees exactly, loaded or not: CSV, counters at stop, status topic, DDS stream.
  // One DDS odometry message per published sweep, stamped with its sweep end, plus any dead-reckoned ones.
  EXPECT_EQ(counter("odometry_published"), published);
  EXPECT_EQ(r.odometry.size(), published + counter("gap_odometry_published")) << logs;
  std::map<int64_t, int> by_stamp;
  for (const auto& m : r.odometry) ++by_stamp[m.t_ns];
  for (const auto& row : r.rows) {
    if (row.published()) {
      EXPECT_EQ(by_stamp[row.t_end_ns], 1) << "sweep seq " << row.seq << " t_end " << row.t_end_ns;
    }
  }
  EXPECT_EQ(counter("sweeps_processed"), r.rows.size());
  // Every sweep liwod assembled is a row or a drop (the replay ended seconds before the stop: none in flight).
  EXPECT_EQ(counter("sweeps_received"), counter("sweeps_processed") + counter("sweeps_dropped"));
  EXPECT_EQ(counter("sweeps_rejected"), rejected);
  EXPECT_EQ(counter("deadline_misses"), misses);
  EXPECT_EQ(counter("publish_errors"), 0u);
  EXPECT_EQ(counter("publish_overflows"), 0u);
  ASSERT_TRUE(r.status.has_value()) << "no status report received";
  EXPECT_EQ(r.status->mode, "lio");
  EXPECT_EQ(r.status->sweeps_processed, r.rows.size());
  EXPECT_EQ(r.status->sweeps_dropped, counter("sweeps_dropped"));
  // Every sweep of the drive is accounted for: a CSV row (published or refused with a reason) or dropped.
  EXPECT_NEAR(static_cast<double>(r.rows.size() + r.status->sweeps_dropped), kDurationS * 10, 1.0);
  EXPECT_EQ(r.status->sweeps_rejected, rejected);
  EXPECT_EQ(r.status->rejections, rejected_by_reason);
  EXPECT_EQ(r.status->deadline_misses, misses);
  EXPECT_EQ(r.status->imu_overflows, 0u);

  // Refused after tracking began: a daemon fault, unless liwod was starved so long that its LiDAR receiver read
  // no packet for 0.2 s (then dead reckoning goes out and a sweep ending before it is refused, said so).
  for (const auto& [reason, n] : refused_after_tracking) {
    if (starved && reason == "behind_dead_reckoning" && counter("gap_odometry_published") > 0) {
      std::printf("NOTE: starved host: %llu sweeps refused as %s\n", static_cast<unsigned long long>(n),
                  reason.c_str());
      continue;
    }
    ADD_FAILURE() << n << " sweeps refused after tracking began: " << reason << "\n" << logs;
  }
  if (!starved) {
    EXPECT_EQ(counter("gap_odometry_published"), 0u) << "dead reckoning without a LiDAR gap";
  }

  // Accuracy of what came out of DDS: the dev host's bound when liwod had the CPU it needed, else (drops, waits
  // for a CPU: the host's doing) a bound only a broken chain exceeds. Deadline misses are judged the same way.
  const auto report = evaluateOdometry(rec, r.odometry);
  EXPECT_EQ(report.pairs.unmatched, 0u);
  EXPECT_LT(report.ate.trans_m.rmse, starved ? kStarvedAteBoundM : kAteBoundM)
      << (starved ? "starved host" : "host kept up");
  if (!starved && !kSanitized) {  // a sanitizer's liwod is slow by construction
    EXPECT_LE(misses, published / 100) << "deadline misses with a CPU to spare";
  }
  std::printf(
      "e2e lio 1x: %zu sweeps, %zu published, %zu rejected, %llu dropped, %zu deadline misses; ATE %.4f m; "
      "end-to-end p50 %.2f p99 %.2f max %.2f ms; waits for a CPU (ms/times scheduled):%s (%s); SIGTERM -> exit "
      "%.3f s\n",
      r.rows.size(), published, rejected, static_cast<unsigned long long>(counter("sweeps_dropped")), misses,
      report.ate.trans_m.rmse, percentile(e2e_ms, 0.5), percentile(e2e_ms, 0.99), percentile(e2e_ms, 1.0),
      waits.c_str(), starved ? "starved" : "kept up", r.stop_s);
}

}  // namespace
