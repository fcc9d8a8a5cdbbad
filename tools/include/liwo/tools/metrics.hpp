#pragma once
// Accuracy metrics of an estimated trajectory against ground truth: ATE after alignment, KITTI-style relative
// drift over path-length segments, and RPE over a fixed time delta. Inputs are associated pairs (same size,
// gt[k] and est[k] at the same time), see eval::associate.
#include <cstddef>
#include <string>
#include <vector>

#include "liwo/tools/trajectory.hpp"

namespace liwo::eval {

// Summary of a list of errors; all NaN (count 0) for an empty list. std is the population standard deviation.
struct ErrorStats {
  std::size_t count = 0;
  double rmse = 0.0, mean = 0.0, median = 0.0, std = 0.0, min = 0.0, max = 0.0;
};
ErrorStats errorStats(std::vector<double> values);

// Absolute trajectory error: per-pose position error (m) and rotation error (deg) after aligning est onto gt.
struct AteResult {
  AlignMode mode = AlignMode::kSE3;
  Alignment alignment;
  ErrorStats trans_m;
  ErrorStats rot_deg;
  std::vector<double> trans_errors_m;  // per pair, in input order
};
AteResult computeAte(const Trajectory& gt, const Trajectory& est, AlignMode mode);

// KITTI odometry metric: for each start pose i and segment length L (path length along the GT), the first pose j
// with dist(j) >= dist(i) + L; error E = (gt_i^-1 gt_j)^-1 (est_i^-1 est_j). Translational drift = |t(E)| / L,
// rotational drift = angle(E) / L. Averages are over all (i, L) pairs, as the KITTI devkit does.
struct SegmentDrift {
  double length_m = 0.0;
  std::size_t count = 0;
  double trans_pct = 0.0;         // mean |t(E)| / L * 100
  double rot_deg_per_100m = 0.0;  // mean angle(E) / L * 100, degrees
};
struct DriftResult {
  std::vector<SegmentDrift> per_length;  // lengths with no segment are left out
  std::size_t count = 0;                 // all segments of all lengths
  double trans_pct = 0.0;                // NaN when count == 0
  double rot_deg_per_100m = 0.0;
};
// step: start a segment at every step-th pose (KITTI: 10 frames at 10 Hz).
DriftResult computeDrift(const Trajectory& gt, const Trajectory& est, const std::vector<double>& lengths_m,
                         std::size_t step = 1);

// KITTI's 100, 200, ..., 800 m.
std::vector<double> kittiSegmentLengths();

// Lengths that fit a sequence with GT path length total_m: the KITTI lengths up to total/2 when at least two of
// them fit, else eight evenly spaced "nice" lengths (1, 2 or 5 x 10^k steps) up to total/2. Empty when the path
// is shorter than 2 cm.
std::vector<double> autoSegmentLengths(double total_m);

// Relative pose error over a fixed time delta: for each i, the first j with t_j >= t_i + delta_s (skipped when
// t_j overshoots by more than half of delta); errors of E as above, translation in m and rotation in degrees.
struct RpeResult {
  double delta_s = 0.0;
  ErrorStats trans_m;
  ErrorStats rot_deg;
};
RpeResult computeRpe(const Trajectory& gt, const Trajectory& est, double delta_s);

// --- the whole evaluation, as liwo-eval runs it -----------------------------------------------------------------
struct EvalOptions {
  AlignMode align = AlignMode::kSE3;
  double max_dt_s = 0.25;                 // largest GT gap to interpolate across
  std::vector<double> segment_lengths_m;  // empty: autoSegmentLengths(GT path length)
  double rpe_delta_s = 1.0;
};

struct EvalReport {
  EvalOptions options;
  std::size_t gt_poses = 0, est_poses = 0;
  Association pairs;                      // GT interpolated at the estimate times
  Trajectory est_aligned;                 // pairs.est with the ATE alignment applied
  double duration_s = 0.0;                // of the matched part
  double gt_length_m = 0.0;               // GT path length over the matched part
  std::vector<double> segment_lengths_m;  // the lengths actually used
  AteResult ate;
  DriftResult drift;  // on est_aligned, so Sim(3) alignment also corrects the scale of the drift
  RpeResult rpe;
};

// Associates, aligns and computes every metric. Throws std::runtime_error when fewer than two estimate poses
// fall inside the ground truth (wrong files or clocks), naming both counts.
EvalReport evaluate(const Trajectory& gt, const Trajectory& est, const EvalOptions& options);

// The report as a JSON document (all metrics, inputs, options, alignment).
std::string reportJson(const EvalReport& report, const std::string& gt_path, const std::string& est_path);

}  // namespace liwo::eval
