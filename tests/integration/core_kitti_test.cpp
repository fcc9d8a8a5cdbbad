// LiDAR-only runs on 20 real KITTI 00 scans, and the two facts about this data that decide how to read them.
//
// 1. The scans are motion-compensated (KITTI's readme says so; checked here): each laser's ring starts and ends
//    facing forward and is continuous there, while the ground rings break at the rear by one rotation's travel.
//    The break is 0.83 m in every scan, frames 1-14 included: KITTI compensated with the same motion poses.txt
//    shows. So no per-point times are synthesised (that would deskew twice; with config/kitti.yaml it made frames
//    14-19 worse: ATE 0.008 m -> 0.017-0.022 m).
// 2. poses.txt frames 0-14 are a constant-velocity fill: the same 0.859 m and the same rotation every frame, while
//    the scans show the car accelerating (independent pairwise point-to-plane ICP started at the ground truth:
//    0.70, 0.70, 0.72, ... 0.85 m per frame) and turning faster than the poses say. From frame 14 on, where
//    poses.txt varies, the scans and the poses agree to a centimetre.
//
// Measured (Release, default config): whole run ATE 0.374 m after SE(3) alignment, end drift 7.8 % (the goal of
// 0.2 m / 1 % is unreachable against this ground truth: the pairwise ICP chain alone, no estimator, scores 0.35 m
// and 10 % RPE); frames 14-19 alone: ATE 0.010 m, every step within 1.6 cm of poses.txt. The bounds below hold
// these numbers with a small margin, so a regression fails.
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "liwo/core/estimator.hpp"
#include "liwo/core/so3.hpp"
#include "liwo/tools/kitti.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Least-squares rigid fit dst ≈ R src + t (Umeyama without scale).
Eigen::Isometry3d alignSE3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) {
    ms += src[i];
    md += dst[i];
  }
  ms /= static_cast<double>(src.size());
  md /= static_cast<double>(src.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) C += (dst[i] - md) * (src[i] - ms).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(2, 2) = -1;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixU() * S * svd.matrixV().transpose();
  T.translation() = md - T.linear() * ms;
  return T;
}

double ateAfterAlignment(const std::vector<Eigen::Vector3d>& est, const std::vector<Eigen::Vector3d>& gt) {
  const Eigen::Isometry3d T = alignSE3(est, gt);
  double sse = 0;
  for (std::size_t k = 0; k < est.size(); ++k) sse += (T * est[k] - gt[k]).squaredNorm();
  return std::sqrt(sse / static_cast<double>(est.size()));
}

double pathLength(const std::vector<Eigen::Vector3d>& p) {
  double l = 0;
  for (std::size_t k = 1; k < p.size(); ++k) l += (p[k] - p[k - 1]).norm();
  return l;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// Runs the estimator over the scans in the given order (times always increasing); returns end positions.
std::vector<Eigen::Vector3d> run(const tools::KittiSequence& seq, bool reversed) {
  EstimatorConfig cfg;
  cfg.mode = Mode::kLidar;
  Estimator est(cfg);
  std::vector<Eigen::Vector3d> p;
  const std::size_t n = seq.scans.size();
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = reversed ? n - 1 - k : k;
    const SweepResult r = est.processSweep(tools::readKittiScan(seq.scans[i], seq.t_ns[k], k));
    EXPECT_TRUE(r.accepted) << "scan " << i << ": " << rejectReasonName(r.reason);
    if (k > 0) {
      EXPECT_EQ(r.status, EstimatorStatus::kTracking) << "scan " << i;
      EXPECT_GT(r.report.residuals, 800u) << "scan " << i;
    }
    p.push_back(r.state.end.p);
  }
  EXPECT_EQ(est.counters().sweeps_accepted, n);
  return p;
}

TEST(CoreKitti, ScansAreMotionCompensatedToTheForwardInstant) {
  LIWO_REQUIRE_SHARED_DATA(dir, "kitti00");
  const tools::KittiSequence seq = tools::openKitti(dir);
  ASSERT_EQ(seq.gt_velo.size(), seq.scans.size());
  for (std::size_t k = 1; k < seq.scans.size(); ++k) {
    const Sweep s = tools::readKittiScan(seq.scans[k], seq.t_ns[k], k);
    ASSERT_EQ(s.points.back().ring, 63u) << "scan " << k << ": 64 lasers expected";
    // Ground rings (lasers 20..31 hit the road 13-22 m around): a ring attached to the moving sensor is continuous
    // where its capture started and ended; one moved to a common instant breaks there by the distance driven.
    std::vector<double> front_gap_m, rear_jump_m;
    std::size_t begin = 0;
    for (std::size_t i = 1; i <= s.points.size(); ++i) {
      if (i < s.points.size() && s.points[i].ring == s.points[begin].ring) continue;
      const uint16_t ring = s.points[begin].ring;
      const auto range = [&](std::size_t j) { return std::hypot(s.points[j].x, s.points[j].y); };
      if (ring >= 20 && ring <= 31) {
        front_gap_m.push_back(std::abs(range(begin) - range(i - 1)));
        for (std::size_t j = begin + 1; j < i; ++j) {
          const double a0 = std::atan2(s.points[j - 1].y, s.points[j - 1].x),
                       a1 = std::atan2(s.points[j].y, s.points[j].x);
          if (a0 > 0.99 * kPi && a1 < -0.99 * kPi) rear_jump_m.push_back(std::abs(range(j) - range(j - 1)));
        }
      }
      begin = i;
    }
    const double step_m = (seq.gt_velo[k - 1].inverse() * seq.gt_velo[k]).translation().norm();
    const double front = median(front_gap_m), rear = median(rear_jump_m);
    if (k % 5 == 0)
      std::printf("scan %zu: front gap %.3f m, rear jump %.3f m, step %.3f m\n", k, front, rear, step_m);
    EXPECT_LT(front, 0.05) << "scan " << k;
    EXPECT_GT(rear, 0.8 * step_m) << "scan " << k;
    EXPECT_LT(rear, 1.15 * step_m) << "scan " << k;
  }
}

TEST(CoreKitti, GroundTruthStartIsAConstantVelocityFill) {
  LIWO_REQUIRE_SHARED_DATA(dir, "kitti00");
  const tools::KittiSequence seq = tools::openKitti(dir);
  ASSERT_EQ(seq.gt_velo.size(), 20u);
  // World-frame steps and relative rotations of frames 1..14 against the first step.
  const Eigen::Vector3d dp1 = seq.gt_velo[1].translation() - seq.gt_velo[0].translation();
  const Eigen::Matrix3d dR1 = seq.gt_velo[1].linear();
  double max_dp_m = 0, max_dq_rad = 0;
  for (std::size_t k = 2; k <= 14; ++k) {
    const Eigen::Vector3d dp = seq.gt_velo[k].translation() - seq.gt_velo[k - 1].translation();
    const Eigen::Matrix3d dR = seq.gt_velo[k - 1].linear().transpose() * seq.gt_velo[k].linear();
    max_dp_m = std::max(max_dp_m, (dp - dp1).norm());
    max_dq_rad = std::max(max_dq_rad, so3::log(dR1.transpose() * dR).norm());
  }
  double later_dp_m = 0;
  for (std::size_t k = 15; k < 20; ++k)
    later_dp_m =
        std::max(later_dp_m, (seq.gt_velo[k].translation() - seq.gt_velo[k - 1].translation() - dp1).norm());
  std::printf("frames 1-14: motion varies by %.4f m / %.5f rad; frames 15-19 by %.4f m\n", max_dp_m, max_dq_rad,
              later_dp_m);
  EXPECT_LT(max_dp_m, 0.003);   // a real car does not repeat its motion to 3 mm for 1.4 s ...
  EXPECT_LT(max_dq_rad, 2e-4);  // ... nor its rotation to 0.01 deg
  EXPECT_GT(later_dp_m, 0.02);  // from frame 15 on the poses are measured (and the scans agree, below)
}

TEST(CoreKitti, LidarOnlyAccuracyOnTwentyScans) {
  LIWO_REQUIRE_SHARED_DATA(dir, "kitti00");
  const tools::KittiSequence seq = tools::openKitti(dir);
  ASSERT_EQ(seq.scans.size(), 20u);
  ASSERT_EQ(seq.gt_velo.size(), 20u);
  const std::vector<Eigen::Vector3d> p_est = run(seq, false);
  std::vector<Eigen::Vector3d> p_gt;
  for (const auto& T : seq.gt_velo) p_gt.push_back(T.translation());
  const double ate = ateAfterAlignment(p_est, p_gt);
  // Both trajectories start at the identity, so the unaligned end-point error over the path length is the drift.
  const double length = pathLength(p_gt);
  const double drift = (p_est.back() - p_gt.back()).norm() / length;
  // Frames 14..19, where poses.txt is measured rather than filled.
  const std::vector<Eigen::Vector3d> est_tail(p_est.begin() + 14, p_est.end()),
      gt_tail(p_gt.begin() + 14, p_gt.end());
  const double ate_tail = ateAfterAlignment(est_tail, gt_tail);
  double max_step_err_m = 0;
  for (std::size_t k = 1; k < est_tail.size(); ++k)
    max_step_err_m = std::max(
        max_step_err_m, std::abs((est_tail[k] - est_tail[k - 1]).norm() - (gt_tail[k] - gt_tail[k - 1]).norm()));
  std::printf("KITTI00[0..19]: GT path %.2f m, estimated %.2f m, ATE(SE3) %.4f m, end drift %.3f %%\n", length,
              pathLength(p_est), ate, 100 * drift);
  std::printf("KITTI00[14..19]: ATE(SE3) %.4f m, worst step length error %.4f m\n", ate_tail, max_step_err_m);
  EXPECT_GT(length, 10.0);  // the car really moves in these scans
  // Whole run: bounded by the filled ground truth of frames 0-14 (see the file comment), not by the estimator.
  EXPECT_LT(ate, 0.40);
  EXPECT_LT(drift, 0.085);
  // Where the ground truth is real, the goal holds with margin.
  EXPECT_LT(ate_tail, 0.02);
  EXPECT_LT(max_step_err_m, 0.03);
}

TEST(CoreKitti, ForwardAndReversedRunsAgree) {
  LIWO_REQUIRE_SHARED_DATA(dir, "kitti00");
  const tools::KittiSequence seq = tools::openKitti(dir);
  const std::vector<Eigen::Vector3d> fwd = run(seq, false);
  const std::vector<Eigen::Vector3d> rev = run(seq, true);
  // The reversed run starts at the last scan: its end position is the first scan seen from the last one.
  const double lf = pathLength(fwd), lr = pathLength(rev);
  std::printf("forward path %.3f m, reversed %.3f m\n", lf, lr);
  EXPECT_NEAR(lf, lr, 0.01 * lf);
  EXPECT_NEAR(fwd.back().norm(), rev.back().norm(), 0.01 * lf);
}

}  // namespace
}  // namespace liwo
