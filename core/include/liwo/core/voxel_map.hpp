#pragma once
// Paper Sec. IV-D: the local map is a hashed volume of 1 m voxels holding at most 20 points each. Points closer
// than a minimum spacing to a stored point of the same voxel are not added (keeps voxels spread out), voxels far
// from the vehicle are dropped, and the neighbour query scans the query's voxel plus its 26 neighbours.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace liwo {

struct VoxelMapConfig {
  double voxel_size_m = 1.0;
  int max_points_per_voxel = 20;
  double min_point_spacing_m = 0.1;
  double max_distance_m = 150.0;  // voxels farther than this from the current position are removed
};

// One xor-shift-multiply round over the packed voxel key: packed keys of neighbouring voxels differ in few low
// bits, and one round spreads them over the buckets at a fraction of a full splitmix64's cost (see
// tests/bench/core_lidar_bench.cpp: BM_HashLookup).
struct VoxelKeyHash {
  std::size_t operator()(uint64_t k) const noexcept {
    k ^= k >> 31;
    k *= 0x9e3779b97f4a7c15ULL;
    return static_cast<std::size_t>(k ^ (k >> 29));
  }
};

class VoxelMap {
 public:
  explicit VoxelMap(const VoxelMapConfig& cfg = {});

  // Adds world points, respecting the per-voxel cap and the minimum spacing.
  void addPoints(const std::vector<Eigen::Vector3d>& points_w);
  // Removes every voxel whose first point lies farther than max_distance_m from `position_w`.
  void removeFarVoxels(const Eigen::Vector3d& position_w);

  // Up to `k` nearest stored points to `query_w` among its voxel and the 26 around it, nearest first, into `out`
  // (cleared first; reuse it across calls to avoid allocation). Returns the number found.
  std::size_t nearest(const Eigen::Vector3d& query_w, std::size_t k, std::vector<Eigen::Vector3d>* out) const;

  std::size_t numVoxels() const { return voxels_.size(); }
  std::size_t numPoints() const { return num_points_; }
  bool empty() const { return voxels_.empty(); }
  void clear();
  const VoxelMapConfig& config() const { return cfg_; }

  // Key of the voxel holding `p` (21 bits per axis; the map covers +-1M voxels around the origin).
  uint64_t keyOf(const Eigen::Vector3d& p) const;

 private:
  struct Voxel {
    std::vector<Eigen::Vector3d> points;
  };
  VoxelMapConfig cfg_;
  double inv_size_;
  std::size_t num_points_ = 0;
  std::unordered_map<uint64_t, Voxel, VoxelKeyHash> voxels_;
};

}  // namespace liwo
