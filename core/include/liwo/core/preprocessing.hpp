#pragma once
// Paper Sec. IV-A.1: down-sampling of a raw sweep (0.5 m voxel grid, one point per voxel, as CT-ICP), range
// gating, removal of invalid returns, and the coarser keypoint grid that selects which points become residuals.
#include <cstddef>
#include <vector>

#include "liwo/core/types.hpp"

namespace liwo {

struct PreprocessConfig {
  double voxel_size_m = 0.5;         // down-sampling grid (paper: 0.5 m)
  double min_range_m = 1.0;          // blind range: returns closer than this hit the vehicle itself
  double max_range_m = 120.0;        // returns farther than this are too sparse to be useful
  int point_stride = 1;              // keep every n-th raw point before anything else (1 = all)
  double keypoint_voxel_m = 1.5;     // grid for residual points (liw_oam uses 1.5 m)
  std::size_t max_keypoints = 1500;  // cap on residual count per sweep; evenly thinned when exceeded (KITTI: 2500
                                     // gives the same trajectory within 1 cm at 1.6x the cost)
};

// Why points were dropped, for the per-sweep report.
struct PreprocessCounts {
  std::size_t input = 0;
  std::size_t invalid = 0;       // NaN / inf coordinates
  std::size_t out_of_range = 0;  // inside the blind range or beyond max range
  std::size_t out_of_time = 0;   // time stamp outside [t_begin, t_end] of the sweep
  std::size_t kept = 0;          // after voxel down-sampling
};

// One point per voxel of `voxel_size_m` (the first valid point seen in each voxel, so the result is a subset of
// real returns, not centroids). Drops invalid, out-of-range and out-of-time points and counts them.
// The first form writes into `out` (cleared first; reusing it across sweeps avoids allocation once warm).
void downsampleSweep(const Sweep& sweep, const PreprocessConfig& cfg, PreprocessCounts* counts,
                     std::vector<Point>& out);
std::vector<Point> downsampleSweep(const Sweep& sweep, const PreprocessConfig& cfg, PreprocessCounts* counts);

// One point per voxel of `voxel_m` from already filtered points; if more than max_count remain, keeps an even
// stride of them (deterministic) so the residual count is bounded.
// The first form writes into `out` (cleared first; must not be `points`).
void gridSubsample(const std::vector<Point>& points, double voxel_m, std::size_t max_count,
                   std::vector<Point>& out);
std::vector<Point> gridSubsample(const std::vector<Point>& points, double voxel_m, std::size_t max_count);

}  // namespace liwo
