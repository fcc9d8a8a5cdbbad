#pragma once
// Test helpers of the simulator tests: the grid caster against brute force, and a file's bytes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_random.hpp"
#include "liwo/tools/sim_scene.hpp"

namespace liwo::sim::testutil {

// `rays` random rays from 1.8 m above the ground within 40 m of the start: the grid (and its ground bounds) must
// give exactly what testing every primitive gives. Returns how many hit something.
inline int compareWithBruteForce(const SimConfig& cfg, const std::string& name, int rays, uint64_t seed) {
  const SceneGeometry& g = cfg.geometry;
  Scene scene(g);
  Rng rng(seed);
  int hits = 0;
  for (int i = 0; i < rays; ++i) {
    const double x = cfg.trajectory.start_xy.x() + 80 * (rng.uniform() - 0.5);
    const double y = cfg.trajectory.start_xy.y() + 80 * (rng.uniform() - 0.5);
    const Eigen::Vector3d o(x, y, g.ground.height(x, y) + 1.8);
    const double az = 2 * M_PI * rng.uniform(), el = (rng.uniform() * 40.0 - 25.0) * M_PI / 180.0;
    const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    double best = 100.0;
    if (auto h = intersectGround(g.ground, o, d, 0, best)) best = h->range_m;
    for (const auto& b : g.boxes)
      if (auto h = intersectBox(b, o, d, 0, best)) best = h->range_m;
    for (const auto& c : g.cylinders)
      if (auto h = intersectCylinder(c, o, d, 0, best)) best = h->range_m;
    for (const auto& s : g.spheres)
      if (auto h = intersectSphere(s, o, d, 0, best)) best = h->range_m;
    const auto h = scene.cast(o, d, 0, 100.0);
    if (best >= 100.0) {
      EXPECT_FALSE(h) << name << " ray " << i;
    } else {
      EXPECT_TRUE(h) << name << " ray " << i;
      if (!h) continue;
      EXPECT_NEAR(h->range_m, best, 1e-3) << name << " ray " << i;
      ++hits;
    }
  }
  return hits;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace liwo::sim::testutil
