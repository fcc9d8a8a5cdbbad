// The full liwo-mode chain with CAN (issue #7's vcan harness): liwo-sim writes a drive, liwod runs on the
// printed config, liwo-replay sends LiDAR and IMU over loopback UDP and the wheel frames onto vcan0, and this
// process takes the odometry over DDS. Run by tests/vm/run-in-vm.sh: on this host's vcan0 where it has one,
// otherwise everything (liwod, replay, reader) runs together inside the QEMU guest.
//
// Sizing under QEMU TCG (measured, docs/measurements.md): the emulated CPU is ~17x slower than native, so
// the default estimator (~35 ms of CPU per sweep natively) cannot run at 10 Hz there. The first test replays at
// 1x, the second at 0.5x with the recorded sensor times (for liwod's clock-rate model; its deadline is the same).
// In the guest (LIWO_VM_GUEST=1) the estimator gets a lighter map search (100 keypoints, coarser
// voxels: ~5 ms natively, ATE 0.010 m vs 0.006 m in liwo-run) and the deadline is scaled from 100 ms to
// kGuestDeadlineMs for the emulator's scheduling; a 12 s drive keeps the whole run under ~2 min. Natively (host
// vcan0) it runs the default estimator with the 100 ms deadline.
#include <gtest/gtest.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <regex>

#include "liwod_e2e_harness.hpp"

namespace {

using namespace liwo::e2e;

constexpr double kDurationS = 12.0;    // also in liwod_e2e_test.sh
constexpr int kGuestDeadlineMs = 400;  // 100 ms on real hardware; see the comment at the top
constexpr size_t kMaxInitialRejections = 15;
// Measured natively: ATE 0.01-0.02 m (liwo-run: 0.006 m default, 0.010 m light config). In the guest the
// emulator may not keep up and the estimator then drops the oldest sweeps (counted): fewer, longer steps, so the
// bound there is looser (measured 0.023-0.080 m with 0-58 of 120 sweeps dropped on a loaded host).
constexpr double kAteBoundM = 0.05;
constexpr double kGuestAteBoundM = 0.15;
// Timing is reported, never asserted (misses and drops depend on the machine); what is asserted is that every
// sweep is accounted for, and enough of them were published for the ATE to mean something.
constexpr size_t kMinPublished = 20;

bool inGuest() {
  const char* e = std::getenv("LIWO_VM_GUEST");
  return e != nullptr && std::string(e) == "1";
}

bool requireVcan() {
  const char* e = std::getenv("LIWO_REQUIRE_VCAN");
  return e != nullptr && std::string(e) == "1";
}

// The chain at `rate` (1: as recorded; else with the recorded sensor times, --keep-sensor-time). Judges it as a
// whole: every sweep accounted for, odometry for each published one, the wheels over CAN, the ATE.
void checkLiwoChain(double rate) {
  const bool guest = inGuest();
  const fs::path work =
      fs::temp_directory_path() / ("liwo_e2e_vm_" + std::to_string(getpid()) + (rate == 1.0 ? "" : "_half"));
  fs::remove_all(work);
  fs::create_directories(work);
  // The drive: simulated by tests/vm/liwod_e2e_test.sh before the guest boots, or here when run directly.
  fs::path rec = work / "sim";
  const auto t_start = std::chrono::steady_clock::now();
  if (const char* e = std::getenv("LIWO_E2E_RECORDING"); e != nullptr && fs::exists(fs::path(e) / "manifest.yaml"))
    rec = e;
  else
    runOk({program("liwo-sim").string(), "--scene", "urban_loop", "--seed", "1", "--duration",
           std::to_string(kDurationS), "--out", rec.string()},
          work / "sim.log", std::chrono::seconds(200));
  const double sim_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  ChainOptions o;
  o.work = work / "run";
  o.recording = rec;
  o.daemon.mode = "liwo";
  o.daemon.domain = 1 + static_cast<int>(getpid() % 200);
  o.daemon.can_iface = "vcan0";
  o.daemon.deadline_ms = guest ? kGuestDeadlineMs : 100;
  if (guest)
    o.daemon.estimator_yaml =
        "preprocess: {max_keypoints: 100, voxel_size_m: 1.0, keypoint_voxel_m: 2.0, point_stride: 4}\n"
        "solver: {max_outer_iterations: 2, max_solver_iterations: 3}\n"
        "lidar: {min_residuals: 30}\n";
  o.replay_args = {"--can-iface", "vcan0", "--rate", rate == 1.0 ? "1" : "0.5"};
  if (rate != 1.0) o.replay_args.push_back("--keep-sensor-time");
  ChainResult r;
  try {
    r = runChain(o);
  } catch (const std::exception& e) {
    FAIL() << e.what() << "\n(kept " << work << ")";
  }
  const std::string logs = tail(r.liwod_log) + tail(r.replay_log);

  ASSERT_TRUE(r.liwod_status.has_value()) << "liwod ignored SIGTERM for 10 s\n" << logs;
  EXPECT_TRUE(WIFEXITED(*r.liwod_status) && WEXITSTATUS(*r.liwod_status) == 0)
      << describeStatus(r.liwod_status) << "\n"
      << logs;
  EXPECT_LT(r.stop_s, 1.0) << "SIGTERM -> exit took " << r.stop_s << " s";

  // All sweeps accounted for: each assembled sweep has a CSV row, published or refused with its reason, and
  // the status report's counters (processed, dropped, rejected by reason, misses) say the same.
  size_t first_published = r.rows.size(), published = 0, rejected = 0, misses = 0;
  std::map<std::string, uint64_t> rejected_by_reason;
  std::vector<double> e2e_ms, cpu_ms;
  for (size_t i = 0; i < r.rows.size(); ++i) {
    const LatencyRow& row = r.rows[i];
    if (row.published()) {
      first_published = std::min(first_published, i);
      ++published;
      misses += row.outcome == "deadline_miss";
      e2e_ms.push_back(row.endToEndMs());
      cpu_ms.push_back(1e-6 * static_cast<double>(row.cpu_ns));
    } else {
      ASSERT_EQ(row.outcome.rfind("rejected:", 0), 0u) << "seq " << row.seq << " outcome '" << row.outcome << "'";
      ++rejected;
      ++rejected_by_reason[row.outcome.substr(9)];
      EXPECT_LT(i, first_published) << "sweep seq " << row.seq << " refused after tracking began: " << row.outcome;
    }
  }
  EXPECT_LE(first_published, kMaxInitialRejections);
  ASSERT_GE(published, kMinPublished) << "too few sweeps published\n" << logs;
  ASSERT_TRUE(r.status.has_value()) << "no status report received\n" << logs;
  EXPECT_EQ(r.status->mode, "liwo");
  EXPECT_EQ(r.status->sweeps_processed, r.rows.size());
  EXPECT_NEAR(static_cast<double>(r.rows.size() + r.status->sweeps_dropped), kDurationS * 10, 1.0);
  EXPECT_EQ(r.status->sweeps_rejected, rejected);
  EXPECT_EQ(r.status->rejections, rejected_by_reason);
  EXPECT_EQ(r.status->deadline_misses, misses);
  EXPECT_EQ(r.status->imu_overflows, 0u);
  EXPECT_EQ(r.status->wheel_overflows, 0u);
  EXPECT_EQ(r.status->clock_jumps, 0u) << "liwod took the replay's sensor-time rate for clock steps\n" << logs;

  // Odometry over DDS for every published sweep, with its sweep-end stamp.
  EXPECT_EQ(r.odometry.size(), published) << logs;
  std::map<int64_t, int> by_stamp;
  for (const auto& m : r.odometry) ++by_stamp[m.t_ns];
  for (const auto& row : r.rows) {
    if (row.published()) {
      EXPECT_EQ(by_stamp[row.t_end_ns], 1) << "sweep seq " << row.seq;
    }
  }
  const auto report = evaluateOdometry(rec, r.odometry);
  EXPECT_EQ(report.pairs.unmatched, 0u);
  // The wheels really came over CAN: 50 Hz frames for the whole drive (a few lost at the start at most).
  EXPECT_GT(r.status->received["wheel"], static_cast<uint64_t>(kDurationS * 50 * 0.8));
  if (rate != 1.0) {
    // liwod saw the rate (its first estimate, from ~0.5 s of data, is within a few per mille).
    EXPECT_TRUE(std::regex_search(readText(r.liwod_log), std::regex(R"(sensor time runs at 0\.(49\d|50\d)x)")))
        << logs;
    // The wheels were used once tracking ran: no report past the first quarter says the sweeps went without them.
    for (size_t i = r.status_history.size() / 4; i < r.status_history.size(); ++i)
      EXPECT_EQ(r.status_history[i].message.find("lio fallback"), std::string::npos)
          << "report " << i << ": " << r.status_history[i].message;
  }
  // Accuracy is asserted when the estimator kept up. When the emulator could not (more than 10 % of the sweeps
  // dropped), the ATE of the remaining, longer steps says nothing about liwo, so it is printed and not judged.
  const bool kept_up = static_cast<double>(r.status->sweeps_dropped) <= 0.1 * kDurationS * 10;
  if (kept_up || !guest)
    EXPECT_LT(report.ate.trans_m.rmse, guest ? kGuestAteBoundM : kAteBoundM);
  else
    std::printf("NOTE: the emulated CPU fell behind (%llu sweeps dropped): ATE %.3f m not judged\n",
                static_cast<unsigned long long>(r.status->sweeps_dropped), report.ate.trans_m.rmse);
  std::printf(
      "e2e liwo over vcan0 (%s, rate %.1f, deadline %d ms): %zu sweeps, %zu published, %zu rejected at start, "
      "%zu misses, %llu dropped; ATE %.4f m; end-to-end p50 %.1f p99 %.1f max %.1f ms; estimator CPU p50 %.1f ms; "
      "SIGTERM -> exit %.3f s; sim %.1f s, total %.1f s\n",
      guest ? "QEMU guest" : "host", rate, o.daemon.deadline_ms, r.rows.size(), published, rejected, misses,
      static_cast<unsigned long long>(r.status->sweeps_dropped), report.ate.trans_m.rmse, percentile(e2e_ms, 0.5),
      percentile(e2e_ms, 0.99), percentile(e2e_ms, 1.0), percentile(cpu_ms, 0.5), r.stop_s, sim_s,
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
  if (!::testing::Test::HasFailure()) fs::remove_all(work);
}

TEST(LiwodE2eVm, LiwoModeOverVcanAndLoopbackPublishesEverySweep) {
  if (if_nametoindex("vcan0") == 0) {
    if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but there is no vcan0";
    GTEST_SKIP() << "no vcan0: run through tests/vm/run-in-vm.sh";
  }
  checkLiwoChain(1.0);
}

// At half speed with the sensor times as recorded: the IMU's clock runs at 0.5x the host's, and liwod's
// SensorClock must map the CAN frames' host receive stamps onto it (and the wheel pulse speeds per sensor
// second). Without that the wheel samples land seconds away from their IMU data and the IMU's clock reads as
// stepping every ~2 s.
TEST(LiwodE2eVm, LiwoModeAtHalfRateWithRecordedSensorTimes) {
  if (if_nametoindex("vcan0") == 0) {
    if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but there is no vcan0";
    GTEST_SKIP() << "no vcan0: run through tests/vm/run-in-vm.sh";
  }
  checkLiwoChain(0.5);
}

}  // namespace
