#include "liwo/core/preprocessing.hpp"

#include <cmath>
#include <cstdint>
#include <unordered_set>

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

struct MixHash {
  std::size_t operator()(uint64_t k) const noexcept {  // splitmix64 finaliser: packed keys are very regular
    k ^= k >> 30;
    k *= 0xbf58476d1ce4e5b9ULL;
    k ^= k >> 27;
    k *= 0x94d049bb133111ebULL;
    k ^= k >> 31;
    return static_cast<std::size_t>(k);
  }
};

}  // namespace

std::vector<Point> downsampleSweep(const Sweep& sweep, const PreprocessConfig& cfg, PreprocessCounts* counts) {
  PreprocessCounts c;
  c.input = sweep.points.size();
  const double inv = 1.0 / cfg.voxel_size_m;
  const double min2 = cfg.min_range_m * cfg.min_range_m;
  const double max2 = cfg.max_range_m * cfg.max_range_m;
  const std::size_t stride = cfg.point_stride > 1 ? static_cast<std::size_t>(cfg.point_stride) : 1;
  std::unordered_set<uint64_t, MixHash> occupied;
  occupied.reserve(sweep.points.size() / stride / 2 + 16);
  std::vector<Point> out;
  out.reserve(sweep.points.size() / stride / 4 + 16);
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
    if (occupied.insert(packVoxel(p.x, p.y, p.z, inv)).second) out.push_back(p);
  }
  c.kept = out.size();
  if (counts != nullptr) *counts = c;
  return out;
}

std::vector<Point> gridSubsample(const std::vector<Point>& points, double voxel_m, std::size_t max_count) {
  const double inv = 1.0 / voxel_m;
  std::unordered_set<uint64_t, MixHash> occupied;
  occupied.reserve(points.size() / 2 + 16);
  std::vector<Point> out;
  out.reserve(points.size() / 4 + 16);
  constexpr float kLimit = static_cast<float>(1 << 20) - 2.f;
  for (const Point& p : points) {
    const float ax = std::abs(p.x * static_cast<float>(inv)), ay = std::abs(p.y * static_cast<float>(inv)),
                az = std::abs(p.z * static_cast<float>(inv));
    if (!(ax < kLimit && ay < kLimit && az < kLimit)) continue;  // also drops NaN; keeps the casts defined
    if (occupied.insert(packVoxel(p.x, p.y, p.z, inv)).second) out.push_back(p);
  }
  if (max_count > 0 && out.size() > max_count) {
    std::vector<Point> thinned;
    thinned.reserve(max_count);
    const double step = static_cast<double>(out.size()) / static_cast<double>(max_count);
    for (std::size_t k = 0; k < max_count; ++k) thinned.push_back(out[static_cast<std::size_t>(k * step)]);
    out.swap(thinned);
  }
  return out;
}

}  // namespace liwo
