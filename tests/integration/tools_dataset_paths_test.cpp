// One drive, one trajectory: a simulated drive written in the KAIST layout (scans cut by time, beginning at any
// azimuth, the sensor turning in 99.9-100.1 ms) gives the same trajectory read natively (liwo-run --format
// kaist) and imported into a recording (liwo-import, then the recording reader liwo-run and liwo-replay use),
// both in the vehicle frame against the dataset's own ground truth. Issue #19: before, the import path made
// 3 ms fragments and double rotations of these scans (1.7 m ATE for a 4.5 cm drive).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "liwo/core/estimator.hpp"
#include "liwo/core/output_frame.hpp"
#include "liwo/tools/import.hpp"
#include "liwo/tools/kaist_writer.hpp"
#include "liwo/tools/metrics.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {
namespace fs = std::filesystem;

struct PathRun {
  eval::Trajectory traj;  // vehicle frame
  std::size_t sweeps = 0;
};

// Feeds IMU/wheel up to each sweep's end (plus one sample), as liwo-run does, and keeps the vehicle poses.
template <typename NextSweep>
PathRun runEstimator(EstimatorConfig cfg, const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel,
                     NextSweep&& next) {
  Estimator est(cfg);
  const Eigen::Isometry3d T_iv = imuToFrame(cfg.extrinsics, OutputFrame::kVehicle);
  PathRun out;
  std::size_t i = 0, w = 0;
  Sweep sweep;
  while (next(sweep)) {
    ++out.sweeps;
    while (i < imu.size() && (i == 0 || imu[i - 1].t_ns <= sweep.t_end_ns)) est.addImu(imu[i++]);
    while (w < wheel.size() && (w == 0 || wheel[w - 1].t_ns <= sweep.t_end_ns)) est.addWheel(wheel[w++]);
    const SweepResult r = est.processSweep(sweep);
    if (!r.accepted || r.status == EstimatorStatus::kInitialising) continue;
    const FrameState f = toFrame(r.state.end, Eigen::Vector3d::Zero(), T_iv);
    out.traj.push_back({1e-9 * static_cast<double>(sweep.t_end_ns), f.p, f.q});
  }
  return out;
}

struct Case {
  double rpm, first_azimuth_deg;
};

class KaistPaths : public ::testing::TestWithParam<Case> {};

TEST_P(KaistPaths, NativeAndImportedGiveTheSameTrajectory) {
  const Case c = GetParam();
  const fs::path dir = fs::temp_directory_path() /
                       ("liwo_paths_" + std::to_string(::getpid()) + "_" + std::to_string(static_cast<int>(c.rpm * 10)));
  fs::remove_all(dir);
  sim::SimConfig scene = sim::loadScene("urban_loop");
  scene.lidar.rpm = c.rpm;
  sim::SimOptions o;
  o.seed = 3;
  o.duration_s = 25.0;
  o.out_dir = dir / "sim";
  o.dbc_path = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
  o.generator = "test";
  sim::runSimulation(scene, o);
  kaist::LayoutWriterOptions ko;
  ko.first_azimuth_deg = c.first_azimuth_deg;
  const kaist::LayoutWriterStats ks = kaist::writeKaistLayout(dir / "sim", dir / "kaist", ko);
  ASSERT_GT(ks.scans, 240u);
  // The scans wander: each begins where the previous one ended.
  EXPECT_GT(std::abs(ks.last_scan_start_deg - ks.first_scan_start_deg), 5.0);

  // Native.
  import::Dataset ds = import::openKaistDataset(dir / "kaist");
  EstimatorConfig cfg;
  cfg.mode = Mode::kLiwo;
  cfg.extrinsics.T_imu_lidar = ds.T_imu_lidar;
  cfg.extrinsics.T_imu_wheel = ds.T_imu_wheel;
  cfg.extrinsics.T_imu_vehicle = ds.T_imu_vehicle;
  cfg.inertial.track_width_m = ds.track_width_m;
  const PathRun native = runEstimator(cfg, ds.imu, ds.wheel, [&](Sweep& s) { return ds.next_sweep(s); });
  const eval::Trajectory gt = ds.ground_truth;

  // Imported.
  import::Dataset ds2 = import::openKaistDataset(dir / "kaist");
  import::writeRecording(ds2, dir / "rec", test::sourceDir() / "config/dbc/liwo_wheel.dbc", "test");
  RecordingReader rec(dir / "rec");
  EstimatorConfig cfg2 = cfg;
  cfg2.extrinsics = recordingExtrinsics(rec.manifest());
  cfg2.inertial.track_width_m = rec.manifest().wheel.track_width_m;
  const PathRun imported = runEstimator(cfg2, rec.imu(), rec.wheel(), [&](Sweep& s) { return rec.nextSweep(s); });
  const auto& st = rec.stats().sweeps;
  fs::remove_all(dir);

  // At least 99 % of rotations complete (only the first and the last are cut short).
  EXPECT_GE(static_cast<double>(st.complete), 0.99 * static_cast<double>(st.complete + st.partial))
      << st.complete << " complete, " << st.partial << " partial";
  EXPECT_LE(st.partial, 2u);
  EXPECT_NEAR(static_cast<double>(imported.sweeps), static_cast<double>(native.sweeps), 2.0);

  const double ate_native = eval::evaluate(gt, native.traj, eval::EvalOptions{}).ate.trans_m.rmse;
  const double ate_imported = eval::evaluate(gt, imported.traj, eval::EvalOptions{}).ate.trans_m.rmse;
  std::printf("rpm %.1f, first scan at %.1f deg: native %.4f m, imported %.4f m (%llu complete, %llu partial)\n",
              c.rpm, c.first_azimuth_deg, ate_native, ate_imported, static_cast<unsigned long long>(st.complete),
              static_cast<unsigned long long>(st.partial));
  EXPECT_LT(ate_native, 0.05);
  // Within 10 %, or 5 mm where both are a centimetre (the two paths cut rotations at different azimuths).
  EXPECT_LE(std::abs(ate_imported - ate_native), std::max(0.1 * ate_native, 0.005));
}

INSTANTIATE_TEST_SUITE_P(StartAndPeriod, KaistPaths,
                         ::testing::Values(Case{599.4, 12.9}, Case{600.6, 187.3}, Case{599.9, 359.6}));

}  // namespace
}  // namespace liwo
