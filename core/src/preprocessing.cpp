#include "liwo/core/preprocessing.hpp"

#include <cmath>
#include <cstdint>
#include <vector>

namespace liwo {
namespace {

// Packs a voxel index into 64 bits (21 bits per axis, +-1M voxels): a set of integers is cheaper than of triples.
uint64_t packVoxel(float x, float y, float z, double inv_size) {
  constexpr int64_t kOffset = 1 << 20;
  constexpr uint64_t kMask = (uint64_t{1} << 21) - 1;
  const auto ix = static_cast<uint64_t>(static_cast<int64_t>(std::floor(x * inv_size)) + kOffset) & kMask;
  const auto iy = static_cast<uint64_t>(static_cast<int64_t>(std::floor(y * inv_size)) + kOffset) & kMask;
  const auto iz = static_cast<uint64_t>(static_cast<int64_t>(std::floor(z * inv_size)) + kOffset) & kMask;
  return (ix << 42) | (iy << 21) | iz;
}

// Set of packed voxel keys for one call: linear probing over a power-of-two table at load <= 1/2, reused across
// calls on the same thread (no allocation per sweep once warm). ~3x cheaper than std::unordered_set here.
class KeySet {
 public:
  explicit KeySet(std::size_t expected) {
    std::size_t size = 64;
    while (size < 2 * expected) size <<= 1;
    thread_local std::vector<uint64_t> storage;
    storage.assign(size, kEmpty);
    slots_ = storage.data();
    mask_ = size - 1;
  }
  bool insert(uint64_t k) {  // true if k was not in the set (k is never kEmpty: packed keys use 63 bits)
    std::size_t s = mix(k) & mask_;
    while (slots_[s] != kEmpty) {
      if (slots_[s] == k) return false;
      s = (s + 1) & mask_;
    }
    slots_[s] = k;
    return true;
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t{0};
  static uint64_t mix(uint64_t k) {  // splitmix64 finaliser: packed keys are very regular
    k ^= k >> 30;
    k *= 0xbf58476d1ce4e5b9ULL;
    k ^= k >> 27;
    k *= 0x94d049bb133111ebULL;
    return k ^ (k >> 31);
  }
  uint64_t* slots_;
  std::size_t mask_;
};

}  // namespace

void downsampleSweep(const Sweep& sweep, const PreprocessConfig& cfg, PreprocessCounts* counts,
                     std::vector<Point>& out) {
  PreprocessCounts c;
  c.input = sweep.points.size();
  const double inv = 1.0 / cfg.voxel_size_m;
  const double min2 = cfg.min_range_m * cfg.min_range_m;
  const double max2 = cfg.max_range_m * cfg.max_range_m;
  const std::size_t stride = cfg.point_stride > 1 ? static_cast<std::size_t>(cfg.point_stride) : 1;
  KeySet occupied(sweep.points.size() / stride + 16);
  out.clear();
  for (std::size_t i = 0; i < sweep.points.size(); i += stride) {
    const Point& p = sweep.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
      ++c.invalid;
      continue;
    }
    const double r2 = double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z;
    if (r2 < min2 || r2 > max2 || std::abs(p.x * inv) > 1e6 || std::abs(p.y * inv) > 1e6 ||
        std::abs(p.z * inv) > 1e6) {
      ++c.out_of_range;
      continue;
    }
    if (p.t_ns < sweep.t_begin_ns || p.t_ns > sweep.t_end_ns) {
      ++c.out_of_time;
      continue;
    }
    if (occupied.insert(packVoxel(p.x, p.y, p.z, inv))) out.push_back(p);
  }
  c.kept = out.size();
  if (counts != nullptr) *counts = c;
}

std::vector<Point> downsampleSweep(const Sweep& sweep, const PreprocessConfig& cfg, PreprocessCounts* counts) {
  std::vector<Point> out;
  out.reserve(sweep.points.size() / 4 + 16);
  downsampleSweep(sweep, cfg, counts, out);
  return out;
}

void gridSubsample(const std::vector<Point>& points, double voxel_m, std::size_t max_count,
                   std::vector<Point>& out) {
  const double inv = 1.0 / voxel_m;
  KeySet occupied(points.size() + 16);
  out.clear();
  constexpr float kLimit = static_cast<float>(1 << 20) - 2.f;
  for (const Point& p : points) {
    const float ax = std::abs(p.x * static_cast<float>(inv)), ay = std::abs(p.y * static_cast<float>(inv)),
                az = std::abs(p.z * static_cast<float>(inv));
    if (!(ax < kLimit && ay < kLimit && az < kLimit)) continue;  // also drops NaN; keeps the casts defined
    if (occupied.insert(packVoxel(p.x, p.y, p.z, inv))) out.push_back(p);
  }
  if (max_count > 0 && out.size() > max_count) {
    // In place: the source index k * step >= k, so nothing is overwritten before it is read.
    const double step = static_cast<double>(out.size()) / static_cast<double>(max_count);
    for (std::size_t k = 0; k < max_count; ++k) out[k] = out[static_cast<std::size_t>(k * step)];
    out.resize(max_count);
  }
}

std::vector<Point> gridSubsample(const std::vector<Point>& points, double voxel_m, std::size_t max_count) {
  std::vector<Point> out;
  out.reserve(points.size() / 4 + 16);
  gridSubsample(points, voxel_m, max_count, out);
  return out;
}

}  // namespace liwo
