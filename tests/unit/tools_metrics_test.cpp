// ATE, KITTI drift and RPE against hand-computed cases.
#include <gtest/gtest.h>

#include <cmath>

#include "liwo/tools/metrics.hpp"

namespace liwo::eval {
namespace {

StampedPose pose(double t_s, const Eigen::Vector3d& p, double yaw_rad = 0.0) {
  StampedPose s;
  s.t_s = t_s;
  s.p = p;
  s.q = Eigen::Quaterniond(Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()));
  return s;
}

// A straight drive along x at speed_mps sampled at rate_hz, for n poses.
Trajectory straight(int n, double rate_hz, double speed_mps, double scale = 1.0) {
  Trajectory t;
  for (int i = 0; i < n; ++i)
    t.push_back(pose(i / rate_hz, Eigen::Vector3d(scale * speed_mps * i / rate_hz, 0, 0)));
  return t;
}

// A planar figure with turns, so alignment is well conditioned.
Trajectory loop(int n) {
  Trajectory t;
  for (int i = 0; i < n; ++i) {
    const double a = 0.05 * i;
    t.push_back(pose(0.1 * i, Eigen::Vector3d(20 * std::cos(a), 10 * std::sin(2 * a), 0.5 * std::sin(a)), a));
  }
  return t;
}

TEST(ErrorStats, HandComputed) {
  const ErrorStats s = errorStats({3.0, 4.0});
  EXPECT_EQ(s.count, 2u);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(12.5));
  EXPECT_DOUBLE_EQ(s.mean, 3.5);
  EXPECT_DOUBLE_EQ(s.median, 3.5);
  EXPECT_DOUBLE_EQ(s.std, 0.5);
  EXPECT_DOUBLE_EQ(s.min, 3.0);
  EXPECT_DOUBLE_EQ(s.max, 4.0);
  const ErrorStats o = errorStats({10.0, 1.0, 2.0});
  EXPECT_DOUBLE_EQ(o.median, 2.0);
  EXPECT_DOUBLE_EQ(o.mean, 13.0 / 3.0);
  EXPECT_DOUBLE_EQ(o.rmse, std::sqrt(105.0 / 3.0));
  const ErrorStats e = errorStats({});
  EXPECT_EQ(e.count, 0u);
  EXPECT_TRUE(std::isnan(e.rmse));
}

TEST(Ate, KnownOffsetWithoutAlignmentAndRemovedByAlignment) {
  const Trajectory gt = loop(200);
  Trajectory est = gt;
  for (auto& s : est) s.p += Eigen::Vector3d(0.3, 0.4, 0.0);  // 0.5 m everywhere
  const AteResult none = computeAte(gt, est, AlignMode::kNone);
  EXPECT_NEAR(none.trans_m.rmse, 0.5, 1e-12);
  EXPECT_NEAR(none.trans_m.max, 0.5, 1e-12);
  EXPECT_NEAR(none.trans_m.std, 0.0, 1e-12);
  EXPECT_NEAR(none.rot_deg.max, 0.0, 1e-9);
  const AteResult se3 = computeAte(gt, est, AlignMode::kSE3);
  EXPECT_NEAR(se3.trans_m.rmse, 0.0, 1e-9);
  EXPECT_NEAR((se3.alignment.t - Eigen::Vector3d(-0.3, -0.4, 0.0)).norm(), 0.0, 1e-9);
}

TEST(Ate, OneDisplacedPoseGivesRmseOverRootN) {
  const Trajectory gt = loop(100);
  Trajectory est = gt;
  est[37].p.z() += 2.0;
  const AteResult r = computeAte(gt, est, AlignMode::kNone);
  EXPECT_NEAR(r.trans_m.rmse, 2.0 / std::sqrt(100.0), 1e-12);
  EXPECT_NEAR(r.trans_m.mean, 0.02, 1e-12);
  EXPECT_NEAR(r.trans_m.median, 0.0, 1e-12);
  EXPECT_NEAR(r.trans_m.max, 2.0, 1e-12);
  EXPECT_NEAR(r.trans_errors_m[37], 2.0, 1e-12);
}

TEST(Ate, RotationErrorInDegrees) {
  const Trajectory gt = loop(50);
  Trajectory est = gt;
  for (auto& s : est)
    s.q = s.q * Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180.0 * 3.0, Eigen::Vector3d::UnitX()));
  const AteResult r = computeAte(gt, est, AlignMode::kNone);
  EXPECT_NEAR(r.rot_deg.mean, 3.0, 1e-9);
  EXPECT_NEAR(r.trans_m.max, 0.0, 1e-12);
}

TEST(Ate, Sim3RecoversScaleAndSe3DoesNot) {
  const Trajectory gt = loop(300);
  Alignment warp;
  warp.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0, 0.6, 0.8)).toRotationMatrix();
  warp.t = Eigen::Vector3d(100, -50, 3);
  warp.scale = 0.5;  // e.g. a monocular estimate at half size
  const Trajectory est = transformed(gt, warp);
  const AteResult sim3 = computeAte(gt, est, AlignMode::kSim3);
  EXPECT_NEAR(sim3.alignment.scale, 2.0, 1e-12);
  EXPECT_NEAR(sim3.trans_m.rmse, 0.0, 1e-9);
  EXPECT_NEAR(sim3.rot_deg.max, 0.0, 1e-6);
  const AteResult se3 = computeAte(gt, est, AlignMode::kSE3);
  EXPECT_DOUBLE_EQ(se3.alignment.scale, 1.0);
  EXPECT_GT(se3.trans_m.rmse, 1.0);
  EXPECT_THROW(computeAte(gt, Trajectory(est.begin(), est.begin() + 5), AlignMode::kSE3), std::invalid_argument);
}

TEST(Drift, StraightLineWithScaleErrorGivesTheExactPercentage) {
  const Trajectory gt = straight(1001, 1.0, 1.0);         // 1 m per pose, 1000 m
  const Trajectory est = straight(1001, 1.0, 1.0, 1.02);  // odometry reading 2 % long
  const DriftResult d = computeDrift(gt, est, kittiSegmentLengths());
  ASSERT_EQ(d.per_length.size(), 8u);
  for (const auto& seg : d.per_length) {
    EXPECT_NEAR(seg.trans_pct, 2.0, 1e-9) << seg.length_m;
    EXPECT_NEAR(seg.rot_deg_per_100m, 0.0, 1e-9);
    EXPECT_EQ(seg.count, static_cast<std::size_t>(1001 - seg.length_m)) << seg.length_m;
  }
  EXPECT_NEAR(d.trans_pct, 2.0, 1e-9);
  EXPECT_EQ(d.count, std::size_t{901 + 801 + 701 + 601 + 501 + 401 + 301 + 201});
  const DriftResult stepped = computeDrift(gt, est, {100.0}, 10);
  EXPECT_EQ(stepped.count, 91u);  // starts 0, 10, ..., 900
  EXPECT_NEAR(stepped.trans_pct, 2.0, 1e-9);
}

TEST(Drift, ConstantYawDriftGivesDegreesPer100m) {
  Trajectory gt = straight(401, 1.0, 1.0);
  Trajectory est = gt;
  for (std::size_t i = 0; i < est.size(); ++i)
    est[i].q = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180.0 * 0.01 * double(i), Eigen::Vector3d::UnitZ()));
  const DriftResult d = computeDrift(gt, est, {100.0, 200.0});
  EXPECT_NEAR(d.rot_deg_per_100m, 1.0, 1e-9);  // 0.01 deg per metre
  ASSERT_EQ(d.per_length.size(), 2u);
  EXPECT_NEAR(d.per_length[1].rot_deg_per_100m, 1.0, 1e-9);
}

TEST(Drift, TooShortForTheLengthsGivesNaN) {
  const Trajectory gt = straight(11, 1.0, 1.0);
  const DriftResult d = computeDrift(gt, gt, kittiSegmentLengths());
  EXPECT_EQ(d.count, 0u);
  EXPECT_TRUE(d.per_length.empty());
  EXPECT_TRUE(std::isnan(d.trans_pct));
}

TEST(Drift, AutoSegmentLengths) {
  EXPECT_EQ(autoSegmentLengths(1000.0), (std::vector<double>{100, 200, 300, 400, 500}));
  EXPECT_EQ(autoSegmentLengths(5000.0), kittiSegmentLengths());
  EXPECT_EQ(autoSegmentLengths(300.0), (std::vector<double>{10, 20, 30, 40, 50, 60, 70, 80}));
  EXPECT_EQ(autoSegmentLengths(60.0), (std::vector<double>{2, 4, 6, 8, 10, 12, 14, 16}));
  const auto tiny = autoSegmentLengths(0.5);
  ASSERT_EQ(tiny.size(), 8u);
  EXPECT_LE(tiny.back(), 0.25);
  EXPECT_TRUE(autoSegmentLengths(0.01).empty());
}

TEST(Rpe, FixedTimeDeltaOnAScaledLine) {
  const Trajectory gt = straight(101, 10.0, 2.0);        // 10 Hz, 2 m/s, 10 s
  const Trajectory est = straight(101, 10.0, 2.0, 1.1);  // 10 % too long
  const RpeResult r = computeRpe(gt, est, 1.0);
  EXPECT_EQ(r.trans_m.count, 91u);  // starts 0.0 .. 9.0 s
  EXPECT_NEAR(r.trans_m.rmse, 0.2, 1e-9);
  EXPECT_NEAR(r.trans_m.std, 0.0, 1e-9);
  EXPECT_NEAR(r.rot_deg.max, 0.0, 1e-9);
  EXPECT_EQ(computeRpe(gt, est, 20.0).trans_m.count, 0u);
}

TEST(Rpe, SkipsPairsAcrossAGap) {
  Trajectory gt;
  for (int i = 0; i <= 10; ++i) gt.push_back(pose(0.1 * i, Eigen::Vector3d(0.1 * i, 0, 0)));
  for (int i = 0; i <= 10; ++i) gt.push_back(pose(5.0 + 0.1 * i, Eigen::Vector3d(5.0 + 0.1 * i, 0, 0)));
  const RpeResult r = computeRpe(gt, gt, 0.5);
  EXPECT_EQ(r.trans_m.count, 12u);  // 6 in each burst; none bridging the 4 s gap
  EXPECT_NEAR(r.trans_m.max, 0.0, 1e-12);
}

}  // namespace
}  // namespace liwo::eval
