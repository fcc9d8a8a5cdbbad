// CAN faults through the whole liwo chain (issue #8): liwod in liwo mode on the printed config, LiDAR and IMU
// over loopback UDP, the wheel frames on vcan0 from liwo-replay with a fault, odometry and status over DDS.
// Run by tests/vm/liwod_can_faults_test.sh (drive simulated on the host) through tests/vm/run-in-vm.sh: in the
// QEMU guest where this host has no CAN, else on the host's vcan0. Acceptance figures (each test says why):
//   - wheel frames stop for 3 s: liwod goes on as LIO (odometry for every sweep, no sweep refused after
//     tracking began), reports it (state degraded, "lio fallback" with the count of sweeps without wheels),
//     the decoder restarts once at the gap, and liwo (tracking) resumes when the frames return.
//   - bad checksums, repeated message counters, a counter wrap and a counter jump: the decoder's
//     checksum_errors and counter_repeats equal the injected counts exactly, the wrap costs nothing, the jump is
//     exactly one absurd jump, and no damaged frame becomes a sample.
//   - bus-off and recovery (`ip link set vcan0 down`, 2 s, `up`): liwo-replay survives ENETDOWN (send failures
//     counted, as many as frames fell in the outage, one reconnect), liwod's receiver disconnects and reconnects,
//     wheel data resume within 0.5 s of the link coming up, and odometry never stops.
// With LIWO_CAN_FAULT_TABLE=1 the one test that runs is the fault table (scripts/fault-table-can): every case
// on a longer drive, one TABLE-ROW json line each, nothing asserted beyond liwod surviving.
//
// Sizing under QEMU TCG as in liwod_e2e_test.cpp: a light estimator config and a 400 ms deadline in the guest.
// When the emulated CPU falls behind, liwod drops the oldest sweeps (counted); the accuracy figures are then
// printed, not judged, with the number of sweeps dropped.
#include <gtest/gtest.h>
#include <net/if.h>
#include <unistd.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>

#include "liwod_e2e_harness.hpp"

namespace {

using namespace liwo::e2e;

bool envIs(const char* name, const char* value) {
  const char* e = std::getenv(name);
  return e != nullptr && std::string(e) == value;
}
bool inGuest() {
  return envIs("LIWO_VM_GUEST", "1");
}
bool tableMode() {
  return envIs("LIWO_CAN_FAULT_TABLE", "1");
}

constexpr int kGuestDeadlineMs = 400;
constexpr double kGuestAteBoundM = 0.15;  // as liwod_e2e_test (measured 0.023-0.080 m in the guest)
constexpr double kHostAteBoundM = 0.05;

// "name value name value ..." after `prefix` on the last line of `log` that has it.
std::map<std::string, int64_t> numbersAfter(const std::string& log, const std::string& prefix) {
  std::map<std::string, int64_t> out;
  const size_t at = log.rfind(prefix);
  if (at == std::string::npos) return out;
  const size_t end = log.find('\n', at);
  const std::string line = log.substr(at + prefix.size(), end == std::string::npos ? std::string::npos : end - at);
  static const std::regex kv(R"(([a-z_]+) (-?[0-9]+))");
  for (auto it = std::sregex_iterator(line.begin(), line.end(), kv); it != std::sregex_iterator(); ++it)
    out[(*it)[1]] = std::stoll((*it)[2]);
  return out;
}

const char* stateName(int s) {
  static const char* kNames[] = {"initialising", "tracking", "degraded", "lost"};
  return s >= 0 && s < 4 ? kNames[s] : "?";
}

struct Case {
  std::string name, what;
  std::vector<std::string> replay_args;
  std::vector<std::pair<double, std::string>> during_replay;
};

struct Outcome {
  ChainResult chain;
  std::map<std::string, int64_t> counters, decoder, replay_can;  // liwod stop lines, liwo-replay's CAN line
  YAML::Node replay_faults;                                      // liwo-replay --report-json "faults"
  std::vector<std::string> states;                               // status topic, repeats folded
  std::vector<std::string> messages;                             // distinct status messages (digits kept)
  uint64_t fallback_sweeps = 0;                                  // the largest "lio fallback (N sweeps" seen
  double ate_m = -1.0, ate_max_m = -1.0;
  size_t unmatched = 0;
  size_t published = 0, refused_after_tracking = 0;
  size_t not_published_after_tracking = 0;  // rejected:behind_dead_reckoning: ended before dead-reckoned odometry
  bool clean_stop = false;
  std::string logs;  // tails for failure messages
};

fs::path recording() {
  const char* e = std::getenv("LIWO_E2E_RECORDING");
  if (e == nullptr || !fs::exists(fs::path(e) / "manifest.yaml"))
    throw std::runtime_error("LIWO_E2E_RECORDING does not name a recording (tests/vm/liwod_can_faults_test.sh)");
  return e;
}

Outcome runCase(const Case& c, const fs::path& rec) {
  const bool guest = inGuest();
  ChainOptions o;
  o.work = fs::temp_directory_path() / ("liwo_can_faults_" + std::to_string(getpid())) / c.name;
  fs::remove_all(o.work);
  o.recording = rec;
  o.daemon.mode = "liwo";
  o.daemon.domain = 1 + static_cast<int>(getpid() % 90);
  o.daemon.can_iface = "vcan0";
  o.daemon.deadline_ms = guest ? kGuestDeadlineMs : 100;
  if (guest)
    o.daemon.estimator_yaml =
        "preprocess: {max_keypoints: 100, voxel_size_m: 1.0, keypoint_voxel_m: 2.0, point_stride: 4}\n"
        "solver: {max_outer_iterations: 2, max_solver_iterations: 3}\n"
        "lidar: {min_residuals: 30}\n";
  const fs::path report_json = o.work / "replay.json";
  o.replay_args = {"--can-iface", "vcan0", "--rate", "1", "--seed", "3", "--report-json", report_json.string()};
  o.replay_args.insert(o.replay_args.end(), c.replay_args.begin(), c.replay_args.end());
  o.during_replay = c.during_replay;
  Outcome out;
  out.chain = runChain(o);
  const ChainResult& r = out.chain;
  const std::string log = readText(r.liwod_log);
  out.logs = tail(r.liwod_log) + tail(r.replay_log);
  out.counters = numbersAfter(log, "counters: ");
  out.decoder = numbersAfter(log, "wheel decoder: ");
  // "can vcan0: 590 frames sent, 10 send failures, 1 disconnects, 1 reconnects": numbers before the names.
  static const std::regex can_line(
      R"(can vcan0: ([0-9]+) frames sent, ([0-9]+) send failures, ([0-9]+) disconnects, ([0-9]+) reconnects)");
  std::smatch m;
  if (std::regex_search(r.replay_output, m, can_line)) {
    out.replay_can = {{"frames_sent", std::stoll(m[1])},
                      {"send_failures", std::stoll(m[2])},
                      {"disconnects", std::stoll(m[3])},
                      {"reconnects", std::stoll(m[4])}};
  }
  if (fs::exists(report_json)) out.replay_faults = YAML::LoadFile(report_json.string())["faults"];
  std::set<std::string> seen;
  static const std::regex fallback(R"(lio fallback \(([0-9]+) sweeps)");
  for (const StatusMsg& s : r.status_history) {
    const std::string st = stateName(s.state);
    if (out.states.empty() || out.states.back() != st) out.states.push_back(st);
    if (!s.message.empty() && seen.insert(std::regex_replace(s.message, std::regex("[0-9.]+"), "N")).second)
      out.messages.push_back(s.message);
    if (std::regex_search(s.message, m, fallback))
      out.fallback_sweeps = std::max<uint64_t>(out.fallback_sweeps, std::stoull(m[1]));
  }
  out.clean_stop = r.liwod_status && WIFEXITED(*r.liwod_status) && WEXITSTATUS(*r.liwod_status) == 0;
  size_t first_published = r.rows.size();
  for (size_t i = 0; i < r.rows.size(); ++i) {
    if (r.rows[i].published()) {
      first_published = std::min(first_published, i);
      ++out.published;
    } else if (i > first_published && r.rows[i].outcome == "rejected:behind_dead_reckoning") {
      ++out.not_published_after_tracking;
    } else if (i > first_published) {
      ++out.refused_after_tracking;
    }
  }
  if (r.odometry.size() >= 2) {
    try {
      const auto report = evaluateOdometry(rec, r.odometry);
      out.ate_m = report.ate.trans_m.rmse;
      out.ate_max_m = report.ate.trans_m.max;
      out.unmatched = report.pairs.unmatched;
    } catch (const std::exception& e) {
      out.logs += std::string("evaluation: ") + e.what() + "\n";
    }
  }
  return out;
}

int64_t get(const std::map<std::string, int64_t>& m, const std::string& k) {
  const auto it = m.find(k);
  return it == m.end() ? -1 : it->second;
}

uint64_t fault(const Outcome& o, const char* key) {
  return o.replay_faults && o.replay_faults[key] ? o.replay_faults[key].as<uint64_t>() : 0;
}

// The emulator kept up when at most 10 % of the sweeps were dropped (as liwod_e2e_test).
bool keptUp(const Outcome& o) {
  const int64_t received = get(o.counters, "sweeps_received");
  return received > 0 &&
         static_cast<double>(get(o.counters, "sweeps_dropped")) <= 0.1 * static_cast<double>(received);
}

void printSummary(const Case& c, const Outcome& o) {
  std::string states;
  for (const auto& s : o.states) states += (states.empty() ? "" : ">") + s;
  std::printf(
      "%s (%s): %s; odometry %zu / sweeps %lld (dropped %lld); ATE %.3f m (max %.3f); wheel received %lld "
      "rejected %lld lost %lld; decoder checksum %lld repeats %lld gaps %lld lost %lld absurd %lld restarts "
      "%lld; socket disconnects %lld reconnects %lld; replay can sent %lld failures %lld; fallback sweeps "
      "%llu; clean stop %d\n",
      c.name.c_str(), c.what.c_str(), states.c_str(), o.chain.odometry.size(),
      static_cast<long long>(get(o.counters, "sweeps_received")),
      static_cast<long long>(get(o.counters, "sweeps_dropped")), o.ate_m, o.ate_max_m,
      static_cast<long long>(get(o.counters, "wheel_received")),
      static_cast<long long>(get(o.counters, "wheel_rejected")),
      static_cast<long long>(get(o.counters, "wheel_lost")),
      static_cast<long long>(get(o.decoder, "checksum_errors")),
      static_cast<long long>(get(o.decoder, "counter_repeats")),
      static_cast<long long>(get(o.decoder, "counter_gaps")),
      static_cast<long long>(get(o.decoder, "lost_frames")),
      static_cast<long long>(get(o.decoder, "absurd_jumps")),
      static_cast<long long>(get(o.decoder, "gaps_restarted")),
      static_cast<long long>(get(o.decoder, "disconnects")), static_cast<long long>(get(o.decoder, "reconnects")),
      static_cast<long long>(get(o.replay_can, "frames_sent")),
      static_cast<long long>(get(o.replay_can, "send_failures")),
      static_cast<unsigned long long>(o.fallback_sweeps), o.clean_stop ? 1 : 0);
  for (const auto& msg : o.messages) std::printf("  status message: %s\n", msg.c_str());
  std::fflush(stdout);
}

#define SKIP_UNLESS_VCAN()                                                                        \
  do {                                                                                            \
    if (if_nametoindex("vcan0") == 0) {                                                           \
      if (envIs("LIWO_REQUIRE_VCAN", "1")) FAIL() << "LIWO_REQUIRE_VCAN=1 but there is no vcan0"; \
      GTEST_SKIP() << "no vcan0: run through tests/vm/liwod_can_faults_test.sh";                  \
    }                                                                                             \
  } while (0)

#define SKIP_IN_TABLE_MODE() \
  if (tableMode()) GTEST_SKIP() << "LIWO_CAN_FAULT_TABLE=1: only the table runs"

// The checks every case shares: liwod alive to the end and stopped cleanly, odometry throughout.
void expectSurvived(const Outcome& o) {
  ASSERT_TRUE(o.chain.liwod_status.has_value()) << "liwod ignored SIGTERM\n" << o.logs;
  EXPECT_TRUE(o.clean_stop) << describeStatus(o.chain.liwod_status) << "\n" << o.logs;
  EXPECT_FALSE(o.counters.empty()) << "no counters line at stop\n" << o.logs;
  EXPECT_FALSE(o.decoder.empty()) << "no wheel decoder line at stop\n" << o.logs;
  EXPECT_EQ(o.refused_after_tracking, 0u) << "sweeps refused after tracking began\n" << o.logs;
  if (keptUp(o)) {  // one odometry message per published sweep
    EXPECT_EQ(o.not_published_after_tracking, 0u) << o.logs;
    EXPECT_EQ(o.chain.odometry.size(), o.published) << o.logs;
  } else {
    // An estimator more than 0.5 s behind looks like a LiDAR gap to the stage: dead-reckoned odometry goes out,
    // and a sweep that then ends before it is not published (odometry never goes backwards).
    EXPECT_GE(o.chain.odometry.size(), o.published) << o.logs;
    std::printf(
        "NOTE: emulator behind: %zu odometry messages for %zu published sweeps, %zu sweeps not published\n",
        o.chain.odometry.size(), o.published, o.not_published_after_tracking);
  }
  EXPECT_EQ(o.unmatched, 0u);
}

void expectAccuracy(const Outcome& o, double bound_m) {
  if (keptUp(o) || !inGuest())
    EXPECT_LT(o.ate_m, bound_m) << o.logs;
  else
    std::printf("NOTE: the emulated CPU fell behind (%lld of %lld sweeps dropped): ATE %.3f m not judged\n",
                static_cast<long long>(get(o.counters, "sweeps_dropped")),
                static_cast<long long>(get(o.counters, "sweeps_received")), o.ate_m);
}

// Wheel frames stop for 3 s from 4 s on (of a 12 s drive): liwo must go on as LIO and come back.
// Back to liwo after a wheel outage: a report after the first "lio fallback" one, with the wheels at their rate,
// no longer says the wheels are missing. (The state itself may stay degraded under emulation: late IMU/wheel
// coverage of some sweeps degrades every report period for reasons of its own, seen in CI with the emulator
// keeping up.)
bool wheelsBackInLiwo(const std::vector<StatusMsg>& history) {
  bool outage_seen = false;
  for (const StatusMsg& s : history) {
    const bool wheel_missing = s.message.find("lio fallback") != std::string::npos ||
                               s.message.find("no wheel data") != std::string::npos;
    if (wheel_missing) {
      outage_seen = true;
      continue;
    }
    const auto w = s.rate_hz.find("wheel");
    if (outage_seen && w != s.rate_hz.end() && w->second > 30.0) return true;
  }
  return false;
}

TEST(LiwodCanFaults, WheelFramesStopThenLiwodRunsAsLioAndResumes) {
  SKIP_IN_TABLE_MODE();
  SKIP_UNLESS_VCAN();
  const Case c{"wheel_gap", "wheel frames stop 3 s at 4 s", {"--wheel-gap", "4:3"}, {}};
  Outcome o;
  try {
    o = runCase(c, recording());
  } catch (const std::exception& e) {
    FAIL() << e.what();
  }
  printSummary(c, o);
  expectSurvived(o);
  EXPECT_NEAR(static_cast<double>(fault(o, "wheel_gap_dropped")), 150.0, 1.0);  // 3 s at 50 Hz never sent
  // The decoder saw the gap as a restart (0.5 s max gap) and produced no sample across it.
  EXPECT_GE(get(o.decoder, "gaps_restarted"), 1) << o.logs;
  // Nothing damaged was sent (a repeat can only come from a run of 15 frames the kernel dropped). (Absurd jumps
  // are not asserted: under emulation the replay's frames can arrive in a burst, and pulse speeds over a
  // receive-time interval of microseconds are refused as absurd. Printed.)
  EXPECT_EQ(get(o.decoder, "checksum_errors"), 0);
  if (get(o.decoder, "rx_dropped") == 0) {
    EXPECT_EQ(get(o.decoder, "counter_repeats"), 0);
  }
  // LIO fallback, said and counted: ~28 sweeps end more than 0.2 s after the last wheel sample (fewer when
  // the emulator dropped sweeps).
  // Judged when the emulator kept up (far behind, liwod processes a sweep a second, and those it picks need not
  // fall in the gap; daemon_estimator_stage_test checks the count exactly on the host).
  // Each dropped sweep may be one of the gap's (a run at 11 of 120 dropped counted 19).
  const auto dropped = static_cast<uint64_t>(get(o.counters, "sweeps_dropped"));
  if (keptUp(o)) {
    EXPECT_GE(o.fallback_sweeps + dropped, 20u) << o.logs;
  }
  EXPECT_LE(o.fallback_sweeps, 31u) << o.logs;
  const auto deg = std::find(o.states.begin(), o.states.end(), "degraded");
  ASSERT_NE(deg, o.states.end()) << "never degraded while the wheels were silent";
  // An emulator far behind keeps liwod degraded for other reasons (late inputs).
  if (keptUp(o)) {
    EXPECT_TRUE(wheelsBackInLiwo(o.chain.status_history))
        << "the lio fallback did not end when the wheels returned";
    if (std::find(o.states.begin(), deg, "tracking") !=
        deg) {  // tracking before the outage: expected after it too
      EXPECT_NE(std::find(deg, o.states.end(), "tracking"), o.states.end())
          << "no tracking after the wheels returned";
    }
  }
  bool said = false;
  for (const auto& m : o.messages) said = said || m.find("lio fallback") != std::string::npos;
  if (keptUp(o)) {
    EXPECT_TRUE(said) << "no 'lio fallback' on the status topic";
  }
  ASSERT_TRUE(o.chain.status.has_value());
  EXPECT_EQ(o.chain.status->mode, "liwo");
  EXPECT_GT(o.chain.status->received["wheel"], 350u);  // 9 s of 50 Hz frames, less the start
  expectAccuracy(o, inGuest() ? kGuestAteBoundM : kHostAteBoundM);
}

// Damaged frames: 5 % bad checksums, 5 % repeated message counters (valid checksum), pulse counters rolled
// over at 3 s, and a counter jump (ECU reset) at 8 s, all in one drive.
TEST(LiwodCanFaults, ChecksumAndCounterFaultsAreCountedExactlyAndNotUsed) {
  SKIP_IN_TABLE_MODE();
  SKIP_UNLESS_VCAN();
  const Case c{"wheel_damage",
               "5 % bad checksum, 5 % repeated counter, wrap at 3 s, jump at 8 s",
               {"--bad-wheel-checksum", "0.05", "--bad-wheel-counter", "0.05", "--wheel-counter-wrap", "3",
                "--wheel-counter-jump", "8"},
               {}};
  Outcome o;
  try {
    o = runCase(c, recording());
  } catch (const std::exception& e) {
    FAIL() << e.what();
  }
  printSummary(c, o);
  expectSurvived(o);
  const uint64_t bad_sum = fault(o, "wheel_bad_checksum"), bad_counter = fault(o, "wheel_bad_counter");
  EXPECT_GT(bad_sum, 10u);
  EXPECT_GT(bad_counter, 10u);
  EXPECT_EQ(fault(o, "wheel_counter_wrapped"), 1u);
  // Every sent frame reached liwod's socket or was dropped there by the kernel (receive buffer full: a starved
  // receiver thread under emulation), counted by SO_RXQ_OVFL.
  const int64_t rx_dropped = get(o.decoder, "rx_dropped");
  EXPECT_EQ(get(o.decoder, "frames") + rx_dropped, get(o.replay_can, "frames_sent")) << o.logs;
  if (rx_dropped == 0) {  // exact: each damaged frame is refused for its own reason
    EXPECT_EQ(get(o.decoder, "checksum_errors"), static_cast<int64_t>(bad_sum)) << o.logs;
    EXPECT_EQ(get(o.decoder, "counter_repeats"), static_cast<int64_t>(bad_counter)) << o.logs;
  } else {  // which frames the kernel dropped is unknown: a dropped run of 15 also reads as a repeat
    std::printf("NOTE: liwod's CAN socket dropped %lld frames (receiver starved): counts bounded, not exact\n",
                static_cast<long long>(rx_dropped));
    EXPECT_LE(get(o.decoder, "checksum_errors"), static_cast<int64_t>(bad_sum)) << o.logs;
    EXPECT_GE(get(o.decoder, "checksum_errors"), static_cast<int64_t>(bad_sum) - rx_dropped) << o.logs;
    EXPECT_GE(get(o.decoder, "counter_repeats"), static_cast<int64_t>(bad_counter) - rx_dropped) << o.logs;
  }
  // The jump is one absurd jump; nothing at the wrap. (More only from frames arriving in a burst under
  // emulation, see the wheel-gap test; the unit test tools_replay_test checks the exact count.)
  EXPECT_GE(get(o.decoder, "absurd_jumps"), 1) << o.logs;
  if (keptUp(o)) {
    EXPECT_EQ(get(o.decoder, "absurd_jumps"), 1) << "the jump, and nothing at the wrap\n" << o.logs;
  }
  EXPECT_EQ(get(o.decoder, "short_frames") + get(o.decoder, "time_backwards"), 0);
  // Not used: samples = frames - refused - the first frame and any restart after a stall of more than 0.5 s
  // (each only starts the pulse counters again; none expected, but an emulator can stall).
  EXPECT_EQ(get(o.decoder, "samples"), get(o.decoder, "frames") - get(o.decoder, "checksum_errors") -
                                           get(o.decoder, "counter_repeats") - get(o.decoder, "absurd_jumps") - 1 -
                                           get(o.decoder, "gaps_restarted"));
  // liwod's wheel counters: received = samples stamped on the IMU clock; rejected = refused + early ones.
  EXPECT_EQ(get(o.counters, "wheel_received"), get(o.decoder, "samples") - get(o.decoder, "no_clock"));
  EXPECT_EQ(get(o.counters, "wheel_rejected"), get(o.decoder, "checksum_errors") +
                                                   get(o.decoder, "counter_repeats") +
                                                   get(o.decoder, "absurd_jumps") + get(o.decoder, "no_clock"));
  EXPECT_EQ(get(o.counters, "wheel_lost"), get(o.decoder, "lost_frames"));
  EXPECT_EQ(o.fallback_sweeps, 0u) << "isolated bad frames must not silence the wheels";
  expectAccuracy(o, inGuest() ? kGuestAteBoundM : kHostAteBoundM);
}

// Bus-off and recovery on vcan0: the link goes down at 4 s for 2 s while both programs run.
TEST(LiwodCanFaults, BusOffAndRecoveryResumesTheWheelData) {
  SKIP_IN_TABLE_MODE();
  SKIP_UNLESS_VCAN();
  const Case c{"can_bus_off",
               "vcan0 down 2 s at 4 s, then up",
               {},
               {{4.0, "ip link set vcan0 down"}, {6.0, "ip link set vcan0 up"}}};
  Outcome o;
  try {
    o = runCase(c, recording());
  } catch (const std::exception& e) {
    FAIL() << e.what();
  }
  printSummary(c, o);
  expectSurvived(o);
  ASSERT_EQ(o.chain.command_at_s.size(), 2u);
  // liwo-replay: every frame of the outage failed with ENETDOWN and was counted; the socket came back. The
  // outage lasted between (up started - down returned) and (up returned - down started): `ip` itself is slow
  // under emulation. 50 Hz frames, plus up to 0.2 s (the reopen interval) after `up`, +-5 for the edges.
  ASSERT_EQ(o.chain.command_done_s.size(), 2u);
  const double outage_min_s = o.chain.command_at_s[1] - o.chain.command_done_s[0];
  const double outage_max_s = o.chain.command_done_s[1] - o.chain.command_at_s[0];
  std::printf("outage %.2f..%.2f s\n", outage_min_s, outage_max_s);
  EXPECT_GE(get(o.replay_can, "send_failures"), static_cast<int64_t>(50.0 * outage_min_s) - 5)
      << o.chain.replay_output;
  EXPECT_LE(get(o.replay_can, "send_failures"), static_cast<int64_t>(50.0 * (outage_max_s + 0.2)) + 5)
      << o.chain.replay_output;
  EXPECT_GE(get(o.replay_can, "send_failures"), 25) << "an outage of at least 0.5 s";
  EXPECT_GE(get(o.replay_can, "disconnects"), 1);
  EXPECT_GE(get(o.replay_can, "reconnects"), 1);
  EXPECT_NE(o.chain.replay_output.find("Network is down"), std::string::npos) << o.chain.replay_output;
  // liwod: the receiver noticed, reopened, and lost at most 0.5 s of frames (25) after the link came up.
  EXPECT_GE(get(o.decoder, "disconnects"), 1) << o.logs;
  EXPECT_GE(get(o.decoder, "reconnects"), 1) << o.logs;
  EXPECT_GE(get(o.decoder, "frames") + get(o.decoder, "rx_dropped"), get(o.replay_can, "frames_sent") - 25)
      << o.logs;
  EXPECT_LE(get(o.decoder, "frames"), get(o.replay_can, "frames_sent"));
  EXPECT_GE(get(o.decoder, "gaps_restarted"), 1);
  const std::string log = readText(o.chain.liwod_log);
  EXPECT_NE(log.find("interface down, reconnecting"), std::string::npos) << o.logs;
  EXPECT_NE(log.find("reconnected"), std::string::npos) << o.logs;
  // Wheel data resumed: the last status reports wheels at their rate, and liwo tracking.
  ASSERT_TRUE(o.chain.status.has_value());
  ASSERT_FALSE(o.chain.status_history.empty());
  EXPECT_GT(o.chain.status_history.back().rate_hz["wheel"], 30.0);
  if (keptUp(o)) {
    EXPECT_GE(o.fallback_sweeps + static_cast<uint64_t>(get(o.counters, "sweeps_dropped")), 10u)
        << "the outage was not reported as a lio fallback";
  }
  const auto deg = std::find(o.states.begin(), o.states.end(), "degraded");
  ASSERT_NE(deg, o.states.end()) << "never degraded during the outage";
  if (keptUp(o)) {
    EXPECT_TRUE(wheelsBackInLiwo(o.chain.status_history)) << "the lio fallback did not end after recovery";
    if (std::find(o.states.begin(), deg, "tracking") != deg) {
      EXPECT_NE(std::find(deg, o.states.end(), "tracking"), o.states.end())
          << "not back to tracking after recovery";
    }
  }
  expectAccuracy(o, inGuest() ? kGuestAteBoundM : kHostAteBoundM);
}

// scripts/fault-table-can: every CAN case on one drive (LIWO_CAN_FAULT_TABLE=1, LIWO_CAN_FAULT_CASES=a,b to
// choose), one TABLE-ROW line each for the script to format. Only survival is asserted.
TEST(LiwodCanFaults, Table) {
  if (!tableMode()) GTEST_SKIP() << "the fault table runs with LIWO_CAN_FAULT_TABLE=1 (scripts/fault-table-can)";
  SKIP_UNLESS_VCAN();
  const fs::path rec = recording();
  const char* d = std::getenv("LIWO_CAN_FAULT_DRIVE_S");
  const double drive_s = d != nullptr ? std::stod(d) : 30.0;
  const std::string h = std::to_string(static_cast<int>(drive_s / 2));
  const std::vector<Case> cases = {
      {"baseline", "none (baseline)", {}, {}},
      {"wheel_gap5s",
       "wheel frames stop 5 s at " + h + " s (`--wheel-gap " + h + ":5`)",
       {"--wheel-gap", h + ":5"},
       {}},
      {"wheel_checksum5",
       "wheel 5 % bad checksum (`--bad-wheel-checksum 0.05`)",
       {"--bad-wheel-checksum", "0.05"},
       {}},
      {"wheel_counter_repeat5",
       "wheel 5 % repeated message counter, valid checksum (`--bad-wheel-counter 0.05`)",
       {"--bad-wheel-counter", "0.05"},
       {}},
      {"wheel_counter_wrap",
       "wheel pulse and message counters roll over at " + h + " s (`--wheel-counter-wrap " + h + "`)",
       {"--wheel-counter-wrap", h},
       {}},
      {"wheel_counter_jump",
       "wheel counters jump by half their range at " + h + " s (`--wheel-counter-jump " + h + "`)",
       {"--wheel-counter-jump", h},
       {}},
      {"can_bus_off",
       "CAN bus-off 2 s at " + h + " s (`ip link set vcan0 down`, then `up`)",
       {},
       {{std::stod(h), "ip link set vcan0 down"}, {std::stod(h) + 2.0, "ip link set vcan0 up"}}},
      {"lidar_gap5s_liwo",
       "LiDAR silent 5 s at " + h + " s, liwo (`--lidar-gap " + h + ":5`)",
       {"--lidar-gap", h + ":5"},
       {}},
  };
  const char* only = std::getenv("LIWO_CAN_FAULT_CASES");
  for (const Case& c : cases) {
    if (only != nullptr && *only != '\0' &&
        ("," + std::string(only) + ",").find("," + c.name + ",") == std::string::npos)
      continue;
    Outcome o;
    try {
      o = runCase(c, rec);
    } catch (const std::exception& e) {
      ADD_FAILURE() << c.name << ": " << e.what();
      std::printf("TABLE-ROW {\"name\":\"%s\",\"error\":\"chain failed\"}\n", c.name.c_str());
      continue;
    }
    printSummary(c, o);
    using Json = nlohmann::ordered_json;  // keys in the order of scripts/fault-table-can's columns
    Json faults = Json::object();
    if (o.replay_faults && o.replay_faults.IsMap())
      for (const auto& kv : o.replay_faults) faults[kv.first.as<std::string>()] = kv.second.as<uint64_t>();
    const Json row = {{"name", c.name},
                      {"what", c.what},
                      {"clean_stop", o.clean_stop},
                      {"stop_s", o.chain.stop_s},
                      {"odometry", o.chain.odometry.size()},
                      {"published", o.published},
                      {"refused_after_tracking", o.refused_after_tracking},
                      {"not_published_after_tracking", o.not_published_after_tracking},
                      {"ate_m", o.ate_m},
                      {"ate_max_m", o.ate_max_m},
                      {"unmatched", o.unmatched},
                      {"fallback_sweeps", o.fallback_sweeps},
                      {"states", o.states},
                      {"messages", o.messages},
                      {"counters", o.counters},
                      {"decoder", o.decoder},
                      {"replay_can", o.replay_can},
                      {"faults", faults},
                      {"commands_at_s", o.chain.command_at_s}};
    const std::string line = row.dump(-1, ' ', false, Json::error_handler_t::replace);  // one line
    std::printf("TABLE-ROW %s\n", line.c_str());
    std::fflush(stdout);
    EXPECT_TRUE(o.clean_stop) << c.name << "\n" << o.logs;
  }
}

}  // namespace
