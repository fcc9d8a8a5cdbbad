#include "liwo/core/voxel_map.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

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

// The 26 neighbour offsets, faces first, then edges, then corners: the nearer voxels fill the k best early, so
// the farther ones are more often skipped by their box distance.
struct Offset {
  int8_t dx, dy, dz;
};
constexpr std::array<Offset, 26> neighbourOffsets() {
  std::array<Offset, 26> out{};
  std::size_t n = 0;
  for (int ring = 1; ring <= 3; ++ring)
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz)
          if ((dx != 0) + (dy != 0) + (dz != 0) == ring)
            out[n++] = {static_cast<int8_t>(dx), static_cast<int8_t>(dy), static_cast<int8_t>(dz)};
  return out;
}
constexpr std::array<Offset, 26> kNeighbours = neighbourOffsets();

}  // namespace

VoxelMap::VoxelMap(const VoxelMapConfig& cfg)
    : cfg_(cfg),
      inv_size_(1.0 / cfg.voxel_size_m),
      cap_(static_cast<std::size_t>(std::max(cfg.max_points_per_voxel, 1))) {
  clear();
}

uint64_t VoxelMap::keyOf(const Eigen::Vector3d& p) const {
  return pack(static_cast<int64_t>(std::floor(p.x() * inv_size_)),
              static_cast<int64_t>(std::floor(p.y() * inv_size_)),
              static_cast<int64_t>(std::floor(p.z() * inv_size_)));
}

std::size_t VoxelMap::findSlot(uint64_t key) const {
  std::size_t s = VoxelKeyHash{}(key)&mask_;
  while (slot_key_[s] != key && slot_key_[s] != kEmpty) s = (s + 1) & mask_;
  return s;
}

void VoxelMap::growTable() {
  const std::size_t size = 2 * slot_key_.size();
  slot_key_.assign(size, kEmpty);
  slot_voxel_.assign(size, 0);
  mask_ = size - 1;
  for (uint32_t v = 0; v < voxel_key_.size(); ++v) {
    const std::size_t s = findSlot(voxel_key_[v]);
    slot_key_[s] = voxel_key_[v];
    slot_voxel_[s] = v;
  }
}

uint32_t VoxelMap::findOrAddVoxel(uint64_t key) {
  std::size_t s = findSlot(key);
  if (slot_key_[s] == key) return slot_voxel_[s];
  if (2 * (voxel_key_.size() + 1) > slot_key_.size()) {  // keep the load factor <= 1/2: short probe runs
    growTable();
    s = findSlot(key);
  }
  const auto v = static_cast<uint32_t>(voxel_key_.size());
  slot_key_[s] = key;
  slot_voxel_[s] = v;
  voxel_key_.push_back(key);
  voxel_count_.push_back(0);
  if (v / kVoxelsPerBlock == blocks_.size())  // kept for good: later voxels reuse it after erasures
    blocks_.push_back(std::make_unique<Eigen::Vector3d[]>(kVoxelsPerBlock * cap_));
  return v;
}

void VoxelMap::eraseVoxel(uint32_t v) {
  // Backward-shift deletion: pull later members of the probe run into the hole so lookups need no tombstones.
  std::size_t hole = findSlot(voxel_key_[v]);
  for (std::size_t s = (hole + 1) & mask_; slot_key_[s] != kEmpty; s = (s + 1) & mask_) {
    const std::size_t home = VoxelKeyHash{}(slot_key_[s]) & mask_;
    // The entry at s may move to the hole iff its home is not cyclically inside (hole, s].
    if (((s - home) & mask_) >= ((s - hole) & mask_)) {
      slot_key_[hole] = slot_key_[s];
      slot_voxel_[hole] = slot_voxel_[s];
      hole = s;
    }
  }
  slot_key_[hole] = kEmpty;
  // Keep voxel storage dense: the last voxel moves into v.
  const auto last = static_cast<uint32_t>(voxel_key_.size() - 1);
  num_points_ -= voxel_count_[v];
  if (v != last) {
    voxel_key_[v] = voxel_key_[last];
    voxel_count_[v] = voxel_count_[last];
    std::copy_n(pointsOf(last), voxel_count_[last], pointsOf(v));
    slot_voxel_[findSlot(voxel_key_[v])] = v;
  }
  voxel_key_.pop_back();
  voxel_count_.pop_back();
}

void VoxelMap::addPoints(const std::vector<Eigen::Vector3d>& points_w) {
  const double min2 = cfg_.min_point_spacing_m * cfg_.min_point_spacing_m;
  for (const Eigen::Vector3d& p : points_w) {
    if (!inRange(p, inv_size_)) continue;
    const uint32_t v = findOrAddVoxel(keyOf(p));
    uint32_t& count = voxel_count_[v];
    if (count >= cap_) continue;
    Eigen::Vector3d* pts = pointsOf(v);
    bool too_close = false;
    for (uint32_t i = 0; i < count; ++i) {
      if ((pts[i] - p).squaredNorm() < min2) {
        too_close = true;
        break;
      }
    }
    if (too_close) continue;
    pts[count] = p;
    ++count;
    ++num_points_;
  }
}

void VoxelMap::removeFarVoxels(const Eigen::Vector3d& position_w) {
  const double max2 = cfg_.max_distance_m * cfg_.max_distance_m;
  for (uint32_t v = 0; v < voxel_key_.size();) {
    if (voxel_count_[v] == 0 || (pointsOf(v)[0] - position_w).squaredNorm() > max2) {
      eraseVoxel(v);  // the last voxel now sits at v: look at v again
    } else {
      ++v;
    }
  }
}

std::size_t VoxelMap::nearest(const Eigen::Vector3d& query_w, std::size_t k,
                              std::vector<Eigen::Vector3d>* out) const {
  out->clear();
  if (k == 0 || !inRange(query_w, inv_size_)) return 0;
  // The k best so far, sorted by squared distance (insertion: k is small, most candidates fail the first compare).
  thread_local std::vector<std::pair<double, const Eigen::Vector3d*>> best;
  best.resize(k);
  std::size_t n = 0;
  double worst = std::numeric_limits<double>::infinity();
  const auto scan = [&](uint64_t key) {
    const std::size_t s = findSlot(key);
    if (slot_key_[s] != key) return;
    const uint32_t v = slot_voxel_[s];
    const Eigen::Vector3d* pts = pointsOf(v);
    for (uint32_t i = 0; i < voxel_count_[v]; ++i) {
      const double d2 = (pts[i] - query_w).squaredNorm();
      if (n == k && !(d2 < worst)) continue;
      std::size_t j = n < k ? n++ : k - 1;
      for (; j > 0 && best[j - 1].first > d2; --j) best[j] = best[j - 1];
      best[j] = {d2, pts + i};
      if (n == k) worst = best[k - 1].first;
    }
  };
  const double vx = std::floor(query_w.x() * inv_size_), vy = std::floor(query_w.y() * inv_size_),
               vz = std::floor(query_w.z() * inv_size_);
  const auto cx = static_cast<int64_t>(vx), cy = static_cast<int64_t>(vy), cz = static_cast<int64_t>(vz);
  // Distances from the query to its voxel's low and high faces along each axis.
  const double size = cfg_.voxel_size_m;
  const std::array<double, 3> lo = {query_w.x() - vx * size, query_w.y() - vy * size, query_w.z() - vz * size};
  scan(pack(cx, cy, cz));
  for (const Offset& o : kNeighbours) {
    if (n == k) {  // skip a voxel whose nearest possible point cannot beat the current k-th
      double box2 = 0.0;
      const int8_t d[3] = {o.dx, o.dy, o.dz};
      for (int a = 0; a < 3; ++a) {
        const double g = d[a] < 0 ? lo[a] : d[a] > 0 ? size - lo[a] : 0.0;
        box2 += g * g;
      }
      if (box2 >= worst) continue;
    }
    scan(pack(cx + o.dx, cy + o.dy, cz + o.dz));
  }
  out->reserve(n);
  for (std::size_t i = 0; i < n; ++i) out->push_back(*best[i].second);
  return n;
}

void VoxelMap::clear() {
  slot_key_.assign(1 << 12, kEmpty);
  slot_voxel_.assign(1 << 12, 0);
  mask_ = slot_key_.size() - 1;
  voxel_key_.clear();
  voxel_count_.clear();  // the point blocks stay allocated for the next voxels
  num_points_ = 0;
}

}  // namespace liwo
