#include "liwo/core/voxel_map.hpp"

#include <algorithm>
#include <cmath>

namespace liwo {
namespace {

constexpr int64_t kOffset = int64_t{1} << 20;
constexpr uint64_t kMask = (uint64_t{1} << 21) - 1;

uint64_t pack(int64_t ix, int64_t iy, int64_t iz) {
  return ((static_cast<uint64_t>(ix + kOffset) & kMask) << 42) |
         ((static_cast<uint64_t>(iy + kOffset) & kMask) << 21) | (static_cast<uint64_t>(iz + kOffset) & kMask);
}

// Inside the +-2^20 voxel range of the key (also excludes NaN/inf): the float-to-integer casts below stay defined.
bool inRange(const Eigen::Vector3d& p, double inv_size) {
  constexpr double kLimit = static_cast<double>(kOffset) - 2.0;
  return (p * inv_size).cwiseAbs().maxCoeff() < kLimit;
}

}  // namespace

VoxelMap::VoxelMap(const VoxelMapConfig& cfg) : cfg_(cfg), inv_size_(1.0 / cfg.voxel_size_m) {
  voxels_.reserve(1 << 16);
}

uint64_t VoxelMap::keyOf(const Eigen::Vector3d& p) const {
  return pack(static_cast<int64_t>(std::floor(p.x() * inv_size_)),
              static_cast<int64_t>(std::floor(p.y() * inv_size_)),
              static_cast<int64_t>(std::floor(p.z() * inv_size_)));
}

void VoxelMap::addPoints(const std::vector<Eigen::Vector3d>& points_w) {
  const double min2 = cfg_.min_point_spacing_m * cfg_.min_point_spacing_m;
  const auto cap = static_cast<std::size_t>(std::max(cfg_.max_points_per_voxel, 1));
  for (const Eigen::Vector3d& p : points_w) {
    if (!inRange(p, inv_size_)) continue;
    Voxel& v = voxels_[keyOf(p)];
    if (v.points.size() >= cap) continue;
    bool too_close = false;
    for (const Eigen::Vector3d& q : v.points) {
      if ((q - p).squaredNorm() < min2) {
        too_close = true;
        break;
      }
    }
    if (too_close) continue;
    if (v.points.empty()) v.points.reserve(cap);
    v.points.push_back(p);
    ++num_points_;
  }
}

void VoxelMap::removeFarVoxels(const Eigen::Vector3d& position_w) {
  const double max2 = cfg_.max_distance_m * cfg_.max_distance_m;
  for (auto it = voxels_.begin(); it != voxels_.end();) {
    if (it->second.points.empty() || (it->second.points.front() - position_w).squaredNorm() > max2) {
      num_points_ -= it->second.points.size();
      it = voxels_.erase(it);
    } else {
      ++it;
    }
  }
}

std::size_t VoxelMap::nearest(const Eigen::Vector3d& query_w, std::size_t k,
                              std::vector<Eigen::Vector3d>* out) const {
  out->clear();
  if (k == 0 || !inRange(query_w, inv_size_)) return 0;
  // Bounded max-heap of (squared distance, point) on the stack-sized scratch; k is small (20).
  thread_local std::vector<std::pair<double, const Eigen::Vector3d*>> heap;
  heap.clear();
  const auto cmp = [](const auto& a, const auto& b) { return a.first < b.first; };
  const auto cx = static_cast<int64_t>(std::floor(query_w.x() * inv_size_));
  const auto cy = static_cast<int64_t>(std::floor(query_w.y() * inv_size_));
  const auto cz = static_cast<int64_t>(std::floor(query_w.z() * inv_size_));
  for (int64_t dx = -1; dx <= 1; ++dx) {
    for (int64_t dy = -1; dy <= 1; ++dy) {
      for (int64_t dz = -1; dz <= 1; ++dz) {
        const auto it = voxels_.find(pack(cx + dx, cy + dy, cz + dz));
        if (it == voxels_.end()) continue;
        for (const Eigen::Vector3d& p : it->second.points) {
          const double d2 = (p - query_w).squaredNorm();
          if (heap.size() < k) {
            heap.emplace_back(d2, &p);
            std::push_heap(heap.begin(), heap.end(), cmp);
          } else if (d2 < heap.front().first) {
            std::pop_heap(heap.begin(), heap.end(), cmp);
            heap.back() = {d2, &p};
            std::push_heap(heap.begin(), heap.end(), cmp);
          }
        }
      }
    }
  }
  std::sort_heap(heap.begin(), heap.end(), cmp);
  out->reserve(heap.size());
  for (const auto& e : heap) out->push_back(*e.second);
  return out->size();
}

void VoxelMap::clear() {
  voxels_.clear();
  num_points_ = 0;
}

}  // namespace liwo
