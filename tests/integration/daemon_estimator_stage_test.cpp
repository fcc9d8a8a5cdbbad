// liwod's estimator stage on a simulated drive (urban_loop, 10 s), driven the way the pipeline drives it: each
// IMU sample in its own call (IMU-rate poses), each sweep once the IMU covers its end. The sweep odometry and the
// high-rate poses must follow the ground truth, and the pose stream must be continuous.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <liwo/daemon/estimator_stage.hpp>
#include <liwo/tools/metrics.hpp>
#include <liwo/tools/recording_reader.hpp>
#include <liwo/tools/sim_recorder.hpp>
#include <liwo/tools/trajectory.hpp>

#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;
using namespace liwo;
using liwo::daemon::EstimatorInput;
using liwo::daemon::EstimatorOutput;
using liwo::daemon::EstimatorStage;
using liwo::daemon::EstimatorState;
using liwo::daemon::OdometryOut;
using liwo::daemon::SweepWithheld;

eval::StampedPose stamped(const OdometryOut& o) {
  return {1e-9 * static_cast<double>(o.t_ns), o.p, o.q};
}

// A fresh urban_loop drive (seed 1) of `duration_s` in a per-process temporary folder named after `tag`.
fs::path simulateUrbanLoop(const std::string& tag, double duration_s) {
  const fs::path dir = fs::temp_directory_path() / ("liwo_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  sim::SimOptions opt;
  opt.seed = 1;
  opt.duration_s = duration_s;
  opt.out_dir = dir;
  opt.dbc_path = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
  opt.generator = tag;
  sim::runSimulation(sim::loadScene("urban_loop"), opt);
  return dir;
}

// The stage's config for `mode` with the recording's extrinsics.
daemon::Config stageConfig(const RecordingReader& rec, Mode mode) {
  daemon::Config cfg;
  cfg.mode = mode;
  cfg.estimator.mode = mode;
  cfg.estimator.extrinsics = recordingExtrinsics(rec.manifest());
  cfg.extrinsics = cfg.estimator.extrinsics;
  return cfg;
}

class DaemonEstimatorStageTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { dir_ = simulateUrbanLoop("estimator_stage_test", 10.0); }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path DaemonEstimatorStageTest::dir_;

TEST_F(DaemonEstimatorStageTest, PosesFollowTheGroundTruthAtImuRate) {
  RecordingReader rec(dir_);
  EstimatorStage stage(stageConfig(rec, Mode::kLio));

  const auto& imu = rec.imu();
  std::vector<OdometryOut> odometry, poses;
  std::vector<EstimatorState> states;
  size_t next = 0, sweeps = 0, rejected = 0;
  Sweep sweep;
  while (rec.nextSweep(sweep)) {
    ++sweeps;
    // Between sweeps: one call per IMU sample up to the sweep's end.
    while (next < imu.size() && imu[next].t_ns < sweep.t_end_ns) {
      const EstimatorOutput out = stage({nullptr, {&imu[next], 1}, {}});
      EXPECT_FALSE(out.odometry);
      EXPECT_FALSE(out.report);
      poses.insert(poses.end(), out.poses.begin(), out.poses.end());
      ++next;
    }
    // The sample that covers the end comes with the sweep, as the pipeline's coverage wait delivers it.
    const std::span<const ImuSample> covering =
        next < imu.size() ? std::span<const ImuSample>(&imu[next++], 1) : std::span<const ImuSample>();
    const EstimatorOutput out = stage({&sweep, covering, {}});
    ASSERT_TRUE(out.report);
    states.push_back(out.state);
    poses.insert(poses.end(), out.poses.begin(), out.poses.end());
    if (out.reject_reason != SweepRejectReason::kNone) {
      // The first second stands still for the static initialisation; nothing else may be refused.
      if (out.reject_reason != SweepRejectReason::kWaitingForInit)
        ++rejected;
      else
        EXPECT_EQ(out.state, EstimatorState::kInitialising);
      EXPECT_FALSE(out.odometry);
      continue;
    }
    ASSERT_TRUE(out.odometry);
    EXPECT_EQ(out.odometry->t_ns, sweep.t_end_ns);
    // Covariances: symmetric with a positive diagonal.
    for (int i = 0; i < 6; ++i) {
      EXPECT_GT(out.odometry->pose_cov[static_cast<size_t>(i * 7)], 0.0);
      EXPECT_GT(out.odometry->twist_cov[static_cast<size_t>(i * 7)], 0.0);
      for (int j = 0; j < 6; ++j)
        EXPECT_NEAR(out.odometry->pose_cov[static_cast<size_t>(i * 6 + j)],
                    out.odometry->pose_cov[static_cast<size_t>(j * 6 + i)], 1e-9);
    }
    odometry.push_back(*out.odometry);
  }
  ASSERT_GE(sweeps, 90u);
  EXPECT_EQ(rejected, 0u);
  EXPECT_GE(odometry.size(), sweeps - 15);
  EXPECT_EQ(states.back(), EstimatorState::kTracking);
  EXPECT_EQ(stage.state(), EstimatorState::kTracking);
  EXPECT_EQ(stage.clockResets(), 0u) << "a steady IMU clock is not a jump";

  const eval::Trajectory gt = eval::readTum(dir_ / "ground_truth.tum");
  eval::Trajectory est_odom, est_pose;
  for (const auto& o : odometry) est_odom.push_back(stamped(o));
  for (const auto& o : poses) est_pose.push_back(stamped(o));
  const eval::Association odom_pairs = eval::associate(gt, est_odom, 0.02);
  ASSERT_EQ(odom_pairs.est_index.size(), est_odom.size());
  const eval::AteResult ate = eval::computeAte(odom_pairs.gt, odom_pairs.est, eval::AlignMode::kSE3);
  EXPECT_LT(ate.trans_m.rmse, 0.05) << "sweep odometry ATE";
  // The high-rate poses, with the odometry's alignment (no refit): dead reckoning over < 0.1 s stays close.
  const eval::Trajectory pose_in_gt = eval::transformed(est_pose, ate.alignment);
  const eval::Association assoc = eval::associate(gt, pose_in_gt, 0.02);
  ASSERT_GT(assoc.est_index.size(), poses.size() / 2);
  double worst_m = 0.0, sum2 = 0.0;
  for (size_t k = 0; k < assoc.est_index.size(); ++k) {
    const double e = (assoc.gt[k].p - assoc.est[k].p).norm();
    worst_m = std::max(worst_m, e);
    sum2 += e * e;
  }
  const double rmse = std::sqrt(sum2 / static_cast<double>(assoc.est_index.size()));
  EXPECT_LT(rmse, 0.05) << "high-rate pose RMSE";
  EXPECT_LT(worst_m, 0.2) << "high-rate pose worst error";

  // Continuity: strictly increasing stamps, no gap longer than a few IMU periods once tracking, small steps.
  ASSERT_GT(poses.size(), 1500u);  // 200 Hz over most of the 10 s
  const double imu_dt_s = 1.0 / rec.manifest().imu.rate_hz;
  double max_gap_s = 0.0, max_step_m = 0.0;
  for (size_t k = 1; k < poses.size(); ++k) {
    ASSERT_GT(poses[k].t_ns, poses[k - 1].t_ns) << "pose " << k;
    max_gap_s = std::max(max_gap_s, 1e-9 * static_cast<double>(poses[k].t_ns - poses[k - 1].t_ns));
    max_step_m = std::max(max_step_m, (poses[k].p - poses[k - 1].p).norm());
  }
  EXPECT_LE(max_gap_s, 2.5 * imu_dt_s);
  EXPECT_LT(max_step_m, 0.3);  // ~12 m/s x 5 ms plus a sweep correction
  std::printf(
      "sweeps %zu, odometry ATE %.3f m, pose RMSE %.3f m (worst %.3f), %zu poses, max gap %.1f ms, "
      "max step %.3f m\n",
      sweeps, ate.trans_m.rmse, rmse, worst_m, poses.size(), max_gap_s * 1e3, max_step_m);
}

// Wheel frames stop for 3 s in liwo mode (CAN silent, bus-off): every sweep is still published (the core finds no
// wheel sample near the sweep and optimises it with IMU and LiDAR only), the stage says "lio fallback" and
// counts exactly the sweeps that ended more than kWheelSilentNs after the newest wheel sample, state degraded
// while it lasts, tracking again once the wheels are back; the accuracy stays that of lio/liwo.
TEST_F(DaemonEstimatorStageTest, WheelSilenceIsALioFallbackSaidCountedAndLeft) {
  RecordingReader rec(dir_);
  EstimatorStage stage(stageConfig(rec, Mode::kLiwo));
  const auto& imu = rec.imu();
  const auto& wheel = rec.wheel();
  ASSERT_FALSE(wheel.empty());
  const int64_t t0 = imu.front().t_ns;
  const int64_t gap_begin = t0 + 4'000'000'000, gap_end = t0 + 7'000'000'000;
  size_t next_imu = 0, next_wheel = 0, sweeps_after_init = 0, published = 0, expected_fallback = 0;
  size_t degraded_in_gap = 0, said_in_gap = 0, tracking_after = 0, sweeps_after = 0;
  std::optional<int64_t> newest_wheel;
  eval::Trajectory odom;
  Sweep sweep;
  while (rec.nextSweep(sweep)) {
    std::vector<WheelSample> wheels;
    while (next_wheel < wheel.size() && wheel[next_wheel].t_ns <= sweep.t_end_ns) {
      const WheelSample& w = wheel[next_wheel++];
      if (w.t_ns >= gap_begin && w.t_ns < gap_end) continue;  // never received
      wheels.push_back(w);
      newest_wheel = w.t_ns;
    }
    while (next_imu < imu.size() && imu[next_imu].t_ns < sweep.t_end_ns)
      stage({nullptr, {&imu[next_imu++], 1}, {}});
    const std::span<const ImuSample> covering =
        next_imu < imu.size() ? std::span<const ImuSample>(&imu[next_imu++], 1) : std::span<const ImuSample>();
    const EstimatorOutput out = stage({&sweep, covering, wheels});
    if (out.reject_reason == SweepRejectReason::kWaitingForInit) continue;
    ++sweeps_after_init;
    if (!out.odometry) continue;
    ++published;
    odom.push_back(stamped(*out.odometry));
    const bool silent = !newest_wheel || sweep.t_end_ns - *newest_wheel > EstimatorStage::kWheelSilentNs;
    expected_fallback += silent;
    if (silent) {
      degraded_in_gap += out.state == EstimatorState::kDegraded;
      said_in_gap += out.message.find("lio fallback") != std::string::npos;
    } else if (sweep.t_end_ns > gap_end + 300'000'000) {
      ++sweeps_after;
      tracking_after += out.state == EstimatorState::kTracking;
      EXPECT_EQ(out.message.find("lio fallback"), std::string::npos) << "still said after the wheels returned";
    }
  }
  EXPECT_EQ(published, sweeps_after_init) << "a sweep without wheels was not published";
  EXPECT_GE(expected_fallback, 25u);  // 3 s of sweeps less the first 0.2 s
  EXPECT_LE(expected_fallback, 30u);
  EXPECT_EQ(stage.wheelFallbackSweeps(), expected_fallback);
  EXPECT_EQ(degraded_in_gap, expected_fallback);
  EXPECT_EQ(said_in_gap, expected_fallback);
  EXPECT_GT(sweeps_after, 20u);
  EXPECT_GE(tracking_after + 2, sweeps_after);  // tracking again (the core may call a sweep or two degraded)
  const eval::Trajectory gt = eval::readTum(dir_ / "ground_truth.tum");
  const eval::Association pairs = eval::associate(gt, odom, 0.02);
  const double ate = eval::computeAte(pairs.gt, pairs.est, eval::AlignMode::kSE3).trans_m.rmse;
  EXPECT_LT(ate, 0.05);
  std::printf("liwo with the wheels silent 4..7 s: %zu sweeps published, %zu without wheels, ATE %.4f m\n",
              published, expected_fallback, ate);
}

// A sensor clock jump (+-1 h, as after a GPS/PTP re-sync) halfway through the drive: the stage restarts the
// estimator on the new time base instead of integrating across the jump (a wild pose) or refusing every later
// sample (odometry stopped for good). Until the fresh estimator is initialised nothing is published, and nothing
// published, before or after, jumps.
struct JumpRun {
  uint64_t resets = 0;
  size_t odometry_before = 0, odometry_after = 0, poses_after = 0;
  EstimatorState state_after_jump = EstimatorState::kTracking;
  std::string message_after_jump;
  double max_step_m = 0.0;
  eval::Trajectory odometry;  // the sweep odometry, stamps with the jump undone
};

JumpRun runWithClockJump(const fs::path& dir, int64_t jump_ns, Mode mode, size_t jump_sweep) {
  RecordingReader rec(dir);
  EstimatorStage stage(stageConfig(rec, mode));
  std::vector<ImuSample> imu = rec.imu();
  JumpRun run;
  std::vector<OdometryOut> all;
  size_t next = 0, sweeps = 0;
  bool jumped = false;
  Sweep sweep;
  while (rec.nextSweep(sweep)) {
    if (++sweeps == jump_sweep) {
      jumped = true;
      for (size_t k = next; k < imu.size(); ++k) imu[k].t_ns += jump_ns;
    }
    if (jumped) {
      sweep.t_begin_ns += jump_ns;
      sweep.t_end_ns += jump_ns;
      for (Point& p : sweep.points) p.t_ns += jump_ns;
    }
    while (next < imu.size() && imu[next].t_ns < sweep.t_end_ns) {
      const EstimatorOutput out = stage({nullptr, {&imu[next], 1}, {}});
      all.insert(all.end(), out.poses.begin(), out.poses.end());
      if (jumped) run.poses_after += out.poses.size();
      ++next;
    }
    const std::span<const ImuSample> covering =
        next < imu.size() ? std::span<const ImuSample>(&imu[next++], 1) : std::span<const ImuSample>();
    const EstimatorOutput out = stage({&sweep, covering, {}});
    all.insert(all.end(), out.poses.begin(), out.poses.end());
    if (sweeps == jump_sweep) {
      run.state_after_jump = out.state;
      run.message_after_jump = out.message;
    }
    if (out.odometry) {
      (jumped ? run.odometry_after : run.odometry_before) += 1;
      all.push_back(*out.odometry);
      OdometryOut o = *out.odometry;
      if (jumped) o.t_ns -= jump_ns;  // back on the ground truth's time base
      run.odometry.push_back(stamped(o));
    }
  }
  // Consecutive outputs in arrival order (odometry and high-rate poses): never a jump in position.
  for (size_t k = 1; k < all.size(); ++k)
    run.max_step_m = std::max(run.max_step_m, (all[k].p - all[k - 1].p).norm());
  run.resets = stage.clockResets();
  return run;
}

TEST_F(DaemonEstimatorStageTest, ClockJumpRestartsTheEstimatorAndContinuesTheTrajectory) {
  const eval::Trajectory gt = eval::readTum(dir_ / "ground_truth.tum");
  for (const Mode mode : {Mode::kLidar, Mode::kLio}) {
    for (const int64_t jump_ns : {int64_t{3'600'000'000'000}, int64_t{-3'600'000'000'000}}) {
      SCOPED_TRACE(std::string(modeName(mode)) + ", jump " + std::to_string(jump_ns / 1'000'000'000) + " s");
      // The vehicle has been driving for 3 s at sweep 70 (about 9 m from the start).
      const JumpRun run = runWithClockJump(dir_, jump_ns, mode, 70);
      EXPECT_EQ(run.resets, 1u);
      EXPECT_GT(run.odometry_before, 50u);
      EXPECT_NE(run.message_after_jump.find("clock jumped"), std::string::npos) << run.message_after_jump;
      EXPECT_LT(run.max_step_m, 1.0) << "the output jumped (a sweep apart at <= 8 m/s: < 0.8 m)";
      if (mode == Mode::kLidar) {
        // No initialisation to wait for: the next sweep restarts the odometry, continuing the trajectory.
        EXPECT_GE(run.odometry_after, 25u);
        const eval::Association pairs = eval::associate(gt, run.odometry, 0.02);
        ASSERT_EQ(pairs.est_index.size(), run.odometry.size());
        const eval::AteResult ate = eval::computeAte(pairs.gt, pairs.est, eval::AlignMode::kSE3);
        EXPECT_LT(ate.trans_m.rmse, 0.3) << "odometry across the restart";
        std::printf("  ATE across the restart %.3f m\n", ate.trans_m.rmse);
      } else {
        // lio restarts from a static initialisation: nothing is published until then.
        EXPECT_EQ(run.state_after_jump, EstimatorState::kInitialising);
        const eval::Association pairs = eval::associate(gt, run.odometry, 0.02);
        const eval::AteResult ate = eval::computeAte(pairs.gt, pairs.est, eval::AlignMode::kSE3);
        std::printf("  lio ATE across the restart %.3f m\n", ate.trans_m.rmse);
      }
      std::printf("%s jump %+lld s: %llu reset(s), odometry %zu before / %zu after, max step %.3f m\n",
                  std::string(modeName(mode)).c_str(), static_cast<long long>(jump_ns / 1'000'000'000),
                  static_cast<unsigned long long>(run.resets), run.odometry_before, run.odometry_after,
                  run.max_step_m);
    }
  }
}

// The estimator behind a live LiDAR (issue #17, a starved host): the sweeps ending in (5.0 s, 5.7 s) are dropped
// (drop-oldest) and the IMU runs 100 ms ahead of the next sweep taken, as when the LiDAR receiver lags the IMU's.
struct BehindRun {
  size_t imu_only_odometry = 0;  // dead-reckoned odometry from IMU-only calls
  bool late_published = false;   // the first sweep after the drops
  SweepWithheld late_withheld = SweepWithheld::kNone;
  SweepRejectReason late_reject = SweepRejectReason::kNone;
  size_t published_after = 0;  // sweeps published after it
};

BehindRun runBehind(const fs::path& dir, int64_t lidar_silent_ns) {
  RecordingReader rec(dir);
  EstimatorStage stage(stageConfig(rec, Mode::kLio));
  const auto& imu = rec.imu();
  const int64_t t0 = imu.front().t_ns;
  const int64_t drop_from = t0 + 5'000'000'000, drop_to = t0 + 5'700'000'000;
  BehindRun run;
  size_t next = 0;
  bool late_seen = false;
  Sweep sweep;
  while (rec.nextSweep(sweep)) {
    if (sweep.t_end_ns > drop_from && sweep.t_end_ns < drop_to) continue;  // dropped: never reaches the stage
    const bool late = !late_seen && sweep.t_end_ns >= drop_to;
    const int64_t imu_until = sweep.t_end_ns + (late ? 100'000'000 : 0);
    while (next < imu.size() && imu[next].t_ns < imu_until) {
      const EstimatorOutput out = stage({nullptr, {&imu[next], 1}, {}, lidar_silent_ns});
      run.imu_only_odometry += out.odometry ? 1 : 0;
      ++next;
    }
    const std::span<const ImuSample> covering =
        !late && next < imu.size() ? std::span<const ImuSample>(&imu[next++], 1) : std::span<const ImuSample>();
    const EstimatorOutput out = stage({&sweep, covering, {}, lidar_silent_ns});
    if (late) {
      late_seen = true;
      run.late_published = out.odometry.has_value();
      run.late_withheld = out.withheld;
      run.late_reject = out.reject_reason;
    } else if (late_seen) {
      run.published_after += out.odometry ? 1 : 0;
    }
  }
  return run;
}

// Packets still arriving (or a sweep waiting): the sweep is late, not missing. No dead reckoning, and it is
// published. The same calls with the LiDAR silent dead-reckon past its end, and then it is refused, saying why.
TEST_F(DaemonEstimatorStageTest, LateSweepWithPacketsArrivingIsPublishedNotDeadReckonedOver) {
  for (const int64_t live_ns : {int64_t{0}, int64_t{1'000'000}}) {
    SCOPED_TRACE("lidar_silent_ns " + std::to_string(live_ns));
    const BehindRun live = runBehind(dir_, live_ns);
    EXPECT_EQ(live.imu_only_odometry, 0u);
    EXPECT_TRUE(live.late_published);
    EXPECT_EQ(live.late_withheld, SweepWithheld::kNone);
    EXPECT_EQ(live.late_reject, SweepRejectReason::kNone);
    EXPECT_GT(live.published_after, 25u);
  }
  const BehindRun silent = runBehind(dir_, INT64_MAX);
  EXPECT_GE(silent.imu_only_odometry, 2u) << "0.5 s into a real gap the odometry is dead-reckoned";
  EXPECT_FALSE(silent.late_published);
  EXPECT_EQ(silent.late_withheld, SweepWithheld::kBehindDeadReckoning);
  EXPECT_EQ(silent.late_reject, SweepRejectReason::kNone);
  EXPECT_GT(silent.published_after, 25u);
}

// LiDAR silent for 5 s (issue #8) while driving: the stage keeps the IMU-rate pose going (dead reckoning), and the
// first sweep after the gap re-locks. With the wheels (liwo) the dead reckoning holds far better than IMU only
// (lio); in neither mode may the re-lock jump by more than the error accumulated over the gap.
struct GapRun {
  size_t odometry = 0, poses_in_gap = 0;
  size_t gap_odometry = 0;        // dead-reckoned odometry messages during the gap
  bool gap_sigma_grows = true;    // their position sigma never shrank
  bool gap_degraded = true;       // every call in the gap reported degraded with a note
  double gap_last_sigma_m = 0.0;  // position sigma (sqrt of the trace) of the last one
  double gap_last_error_m = 0.0;  // its error against the ground truth
  double gap_end_error_m = 0.0;   // high-rate pose vs ground truth just before the first sweep after the gap
  double relock_error_m = 0.0;    // first odometry after the gap vs ground truth
  double relock_jump_m = 0.0;     // first odometry after the gap vs the high-rate pose just before it
  double ate_m = 0.0;
};

GapRun runWithLidarGap(const fs::path& dir, Mode mode, int64_t gap_begin_ns, int64_t gap_ns) {
  RecordingReader rec(dir);
  EstimatorStage stage(stageConfig(rec, mode));
  const auto& imu = rec.imu();
  const auto& wheel = rec.wheel();
  const eval::Trajectory gt = eval::readTum(dir / "ground_truth.tum");
  // Ground-truth position at t (nearest pose; the ground truth is at the IMU rate).
  const auto gt_at = [&](int64_t t_ns) {
    const double t = 1e-9 * static_cast<double>(t_ns);
    const auto it =
        std::lower_bound(gt.begin(), gt.end(), t, [](const eval::StampedPose& p, double v) { return p.t_s < v; });
    return it == gt.end() ? gt.back().p : it->p;
  };
  GapRun run;
  eval::Trajectory odom;
  std::vector<OdometryOut> gap_odom;
  std::vector<OdometryOut> odom_out;
  size_t next_imu = 0, next_wheel = 0;
  bool in_gap_seen = false, relocked = false;
  OdometryOut last_pose;
  const int64_t t0 = imu.front().t_ns;
  // The alignment of the estimator's world frame to the ground truth's, fitted on the odometry before the gap.
  eval::AteResult before;
  bool aligned = false;
  const auto inGt = [&before](const Eigen::Vector3d& p) -> Eigen::Vector3d {
    return before.alignment.scale * before.alignment.R * p + before.alignment.t;
  };
  Sweep sweep;
  while (rec.nextSweep(sweep)) {
    const bool in_gap = sweep.t_end_ns - t0 >= gap_begin_ns && sweep.t_end_ns - t0 < gap_begin_ns + gap_ns;
    std::vector<WheelSample> wheels;
    while (next_wheel < wheel.size() && wheel[next_wheel].t_ns <= sweep.t_end_ns)
      wheels.push_back(wheel[next_wheel++]);
    while (next_imu < imu.size() && imu[next_imu].t_ns < sweep.t_end_ns) {
      const EstimatorOutput out = stage({nullptr, {&imu[next_imu], 1}, {}});
      if (!out.poses.empty()) last_pose = out.poses.back();
      if (in_gap) {
        run.poses_in_gap += out.poses.size();
        // Past the first 0.5 s of the gap every call is degraded and says why.
        if (imu[next_imu].t_ns - t0 > gap_begin_ns + 600'000'000 &&
            (out.state != EstimatorState::kDegraded || out.message.find("dead reckoning") == std::string::npos))
          run.gap_degraded = false;
        if (out.odometry) gap_odom.push_back(*out.odometry);
      } else if (out.odometry) {
        // Only the samples between the gap and the first sweep after it may still carry dead reckoning.
        if (!in_gap_seen || relocked) ADD_FAILURE() << "odometry from an IMU-only call outside the gap";
      }
      ++next_imu;
    }
    const std::span<const ImuSample> covering =
        next_imu < imu.size() ? std::span<const ImuSample>(&imu[next_imu++], 1) : std::span<const ImuSample>();
    if (in_gap) {  // the sweep never arrives; its IMU and wheel samples do
      const EstimatorOutput out = stage({nullptr, covering, wheels});
      if (!out.poses.empty()) last_pose = out.poses.back();
      if (out.odometry) gap_odom.push_back(*out.odometry);
      run.poses_in_gap += out.poses.size();
      in_gap_seen = true;
      continue;
    }
    if (in_gap_seen && !aligned) {
      aligned = true;
      // Fit the alignment on everything before the gap once, then judge the gap's end with it.
      const eval::Association pairs = eval::associate(gt, odom, 0.02);
      before = eval::computeAte(pairs.gt, pairs.est, eval::AlignMode::kSE3);
    }
    const EstimatorOutput out = stage({&sweep, covering, wheels});
    if (!out.odometry) continue;
    ++run.odometry;
    odom.push_back(stamped(*out.odometry));
    if (in_gap_seen && !relocked) {
      relocked = true;
      const Eigen::Vector3d dr = inGt(last_pose.p);
      const Eigen::Vector3d fix = inGt(out.odometry->p);
      run.gap_end_error_m = (dr - gt_at(last_pose.t_ns)).norm();
      run.relock_error_m = (fix - gt_at(out.odometry->t_ns)).norm();
      run.relock_jump_m = (fix - dr).norm();
      run.gap_odometry = gap_odom.size();
      double prev_sigma = 0.0;
      for (const OdometryOut& g : gap_odom) {
        const double sigma = std::sqrt(g.pose_cov[0] + g.pose_cov[7] + g.pose_cov[14]);
        if (sigma < prev_sigma) run.gap_sigma_grows = false;
        prev_sigma = sigma;
      }
      if (!gap_odom.empty()) {
        run.gap_last_sigma_m = prev_sigma;
        run.gap_last_error_m = (inGt(gap_odom.back().p) - gt_at(gap_odom.back().t_ns)).norm();
      }
    }
  }
  const eval::Association pairs = eval::associate(gt, odom, 0.02);
  run.ate_m = eval::computeAte(pairs.gt, pairs.est, eval::AlignMode::kSE3).trans_m.rmse;
  return run;
}

TEST(DaemonEstimatorStageGap, LidarGapIsBridgedByDeadReckoning) {
  const fs::path dir = simulateUrbanLoop("stage_gap_test", 30.0);
  GapRun r[2];
  const Mode modes[2] = {Mode::kLio, Mode::kLiwo};
  for (int k = 0; k < 2; ++k) {
    SCOPED_TRACE(std::string(modeName(modes[k])));
    // 5 s from t = 12 s: the vehicle drives at about 8 m/s through it.
    r[k] = runWithLidarGap(dir, modes[k], 12'000'000'000, 5'000'000'000);
    EXPECT_GT(r[k].poses_in_gap, 900u) << "the IMU-rate pose kept going through the gap (200 Hz x 5 s)";
    EXPECT_GT(r[k].odometry, 230u);
    // The re-lock lands near the truth, and it does not jump further than dead reckoning had drifted (plus the
    // one-sweep motion and the odometry's own error).
    EXPECT_LT(r[k].relock_error_m, 0.5);
    EXPECT_LT(r[k].relock_jump_m, r[k].gap_end_error_m + 1.0);
    // Odometry goes on at 10 Hz from dead reckoning, degraded, with a covariance that grows and covers the error.
    EXPECT_GE(r[k].gap_odometry, 42u);  // 10 Hz from 0.5 s into the gap
    EXPECT_LE(r[k].gap_odometry, 47u);
    EXPECT_TRUE(r[k].gap_sigma_grows);
    EXPECT_TRUE(r[k].gap_degraded);
    EXPECT_LT(r[k].gap_last_error_m, 3.0 * r[k].gap_last_sigma_m) << "the covariance is overconfident";
    std::printf(
        "%s: LiDAR gap 5 s: dead-reckoning error at its end %.3f m, re-lock error %.3f m, jump %.3f m, "
        "ATE %.3f m, %zu poses and %zu odometry in the gap, last: error %.3f m, sigma %.3f m\n",
        std::string(modeName(modes[k])).c_str(), r[k].gap_end_error_m, r[k].relock_error_m, r[k].relock_jump_m,
        r[k].ate_m, r[k].poses_in_gap, r[k].gap_odometry, r[k].gap_last_error_m, r[k].gap_last_sigma_m);
  }
  // The wheels hold the dead reckoning (measured: 0.62 m after 5 s / 40 m with wheels, 1.78 m IMU only).
  EXPECT_LT(r[1].gap_end_error_m, 0.6 * r[0].gap_end_error_m);
  fs::remove_all(dir);
}

// A restart while driving (systemd restarted liwod after a crash, issue #8): the stage starts cold at t = 11 s of
// the drive, on the 130 m straight at 8 m/s. In liwo the wheels give the velocity, so the static initialisation's
// moving start gets odometry going within about the 1 s window; it must then track the ground truth.
TEST(DaemonEstimatorStageRestart, LiwoStartsWhileDriving) {
  const fs::path dir = simulateUrbanLoop("stage_restart_test", 25.0);
  RecordingReader rec(dir);
  EstimatorStage stage(stageConfig(rec, Mode::kLiwo));
  const auto& imu = rec.imu();
  const auto& wheel = rec.wheel();
  const int64_t start_ns = imu.front().t_ns + 11'000'000'000;
  size_t next_imu = 0, next_wheel = 0;
  while (next_imu < imu.size() && imu[next_imu].t_ns < start_ns) ++next_imu;
  while (next_wheel < wheel.size() && wheel[next_wheel].t_ns < start_ns) ++next_wheel;
  eval::Trajectory odom;
  int64_t first_odom_ns = 0;
  Sweep sweep;
  while (rec.nextSweep(sweep)) {
    if (sweep.t_begin_ns < start_ns) continue;
    std::vector<WheelSample> wheels;
    while (next_wheel < wheel.size() && wheel[next_wheel].t_ns <= sweep.t_end_ns)
      wheels.push_back(wheel[next_wheel++]);
    std::vector<ImuSample> samples;
    while (next_imu < imu.size() && imu[next_imu].t_ns <= sweep.t_end_ns) samples.push_back(imu[next_imu++]);
    if (next_imu < imu.size()) samples.push_back(imu[next_imu++]);  // covers the end
    const EstimatorOutput out = stage({&sweep, samples, wheels});
    if (!out.odometry) continue;
    if (first_odom_ns == 0) first_odom_ns = out.odometry->t_ns;
    odom.push_back(stamped(*out.odometry));
  }
  fs::path gt_path = dir / "ground_truth.tum";
  const eval::Trajectory gt = eval::readTum(gt_path);
  fs::remove_all(dir);
  ASSERT_GT(first_odom_ns, 0) << "never initialised while driving";
  const double wait_s = 1e-9 * static_cast<double>(first_odom_ns - start_ns);
  EXPECT_LT(wait_s, 2.0) << "odometry resumed after " << wait_s << " s";
  ASSERT_GT(odom.size(), 100u);
  const eval::Association pairs = eval::associate(gt, odom, 0.02);
  ASSERT_EQ(pairs.est_index.size(), odom.size());
  const eval::AteResult ate = eval::computeAte(pairs.gt, pairs.est, eval::AlignMode::kSE3);
  EXPECT_LT(ate.trans_m.rmse, 0.1);
  std::printf(
      "liwo started at 11 s while driving: first odometry after %.2f s, %zu sweeps, ATE %.3f m (max %.3f)\n",
      wait_s, odom.size(), ate.trans_m.rmse, ate.trans_m.max);
}

}  // namespace
