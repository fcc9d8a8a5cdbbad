// Ray casting against analytic cases, the grid against brute force, and the scene files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_random.hpp"
#include "liwo/tools/sim_scene.hpp"
#include "test_data.hpp"
#include "tools_sim_test_util.hpp"

namespace liwo::sim {
namespace {

const Eigen::Vector3d kO(0, 0, 1);

TEST(SimScene, BoxHitDistanceAndNormal) {
  Box b{Eigen::Vector3d(10, 0, 1), Eigen::Vector3d(1, 2, 1), 0.0, 0.5};
  auto h = intersectBox(b, kO, Eigen::Vector3d::UnitX(), 0, 100);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->range_m, 9.0, 1e-12);
  EXPECT_TRUE(h->normal.isApprox(-Eigen::Vector3d::UnitX()));
  // Rotated by 45 deg: the corner faces the ray at 10 - sqrt(2).
  b.yaw_rad = M_PI / 4;
  b.half_m = Eigen::Vector3d(1, 1, 1);
  h = intersectBox(b, kO, Eigen::Vector3d::UnitX(), 0, 100);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->range_m, 10.0 - std::sqrt(2.0), 1e-12);
  EXPECT_FALSE(intersectBox(b, kO, -Eigen::Vector3d::UnitX(), 0, 100));                       // behind
  EXPECT_FALSE(intersectBox(b, kO, Eigen::Vector3d::UnitX(), 0, 5));                          // beyond t_max
  EXPECT_FALSE(intersectBox(b, Eigen::Vector3d(0, 0, 3), Eigen::Vector3d::UnitX(), 0, 100));  // passes above
}

TEST(SimScene, CylinderSideAndCap) {
  const Cylinder c{Eigen::Vector2d(5, 0), 0.0, 2.0, 0.5, 0.5};
  auto h = intersectCylinder(c, kO, Eigen::Vector3d::UnitX(), 0, 100);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->range_m, 4.5, 1e-12);
  // Oblique ray grazing at y = 0.3: the chord entry at x = 5 - sqrt(0.25 - 0.09).
  h = intersectCylinder(c, Eigen::Vector3d(0, 0.3, 1), Eigen::Vector3d::UnitX(), 0, 100);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->range_m, 5.0 - 0.4, 1e-12);
  // Looking straight down onto the top cap.
  h = intersectCylinder(c, Eigen::Vector3d(5.1, 0, 10), -Eigen::Vector3d::UnitZ(), 0, 100);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->range_m, 8.0, 1e-12);
  EXPECT_TRUE(h->normal.isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_FALSE(intersectCylinder(c, Eigen::Vector3d(0, 0, 2.5), Eigen::Vector3d::UnitX(), 0, 100));
}

TEST(SimScene, SphereHit) {
  const Sphere s{Eigen::Vector3d(0, 7, 1), 2.0, 0.3, true};
  const auto h = intersectSphere(s, kO, Eigen::Vector3d::UnitY(), 0, 100);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->range_m, 5.0, 1e-12);
  EXPECT_TRUE(h->foliage);
  const Eigen::Vector3d d = Eigen::Vector3d(0, 7, 2).normalized();  // tangent: distance to centre 7, r = 2 ...
  const auto h2 = intersectSphere(s, kO, d, 0, 100);
  ASSERT_TRUE(h2);
  EXPECT_NEAR((kO + h2->range_m * d - s.center).norm(), 2.0, 1e-9);
}

TEST(SimScene, GroundPlaneAndHills) {
  Ground g;
  g.slope = Eigen::Vector2d(0.1, 0.0);
  const Eigen::Vector3d down = Eigen::Vector3d(1, 0, -1).normalized();
  auto h = intersectGround(g, Eigen::Vector3d(0, 0, 2), down, 0, 100);
  ASSERT_TRUE(h);
  // z = 2 - s/√2 meets z = 0.1 x = 0.1 s/√2  ->  s = 2√2 / 1.1
  EXPECT_NEAR(h->range_m, 2.0 * std::sqrt(2.0) / 1.1, 1e-12);
  EXPECT_FALSE(intersectGround(g, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d::UnitX(), 0, 10));
  // A hill: the hit lies on the surface, and no earlier point of the ray is below it.
  g.slope.setZero();
  g.hills.push_back({Eigen::Vector2d(30, 0), 5.0, 8.0});
  const Eigen::Vector3d d = Eigen::Vector3d(1, 0.05, -0.02).normalized();
  h = intersectGround(g, Eigen::Vector3d(0, 0, 1.8), d, 0, 200);
  ASSERT_TRUE(h);
  const Eigen::Vector3d p = Eigen::Vector3d(0, 0, 1.8) + h->range_m * d;
  EXPECT_NEAR(p.z(), g.height(p.x(), p.y()), 1e-3);
  EXPECT_LT(p.x(), 30.0);  // hits the front slope
  for (double t = 0; t < h->range_m - 1e-3; t += 0.01) {
    const Eigen::Vector3d q = Eigen::Vector3d(0, 0, 1.8) + t * d;
    ASSERT_GT(q.z(), g.height(q.x(), q.y())) << t;
  }
  // The gradient and Hessian are the derivatives of the height.
  const double e = 1e-5;
  const Eigen::Vector2d gr = g.gradient(25, 3);
  EXPECT_NEAR(gr.x(), (g.height(25 + e, 3) - g.height(25 - e, 3)) / (2 * e), 1e-7);
  EXPECT_NEAR(gr.y(), (g.height(25, 3 + e) - g.height(25, 3 - e)) / (2 * e), 1e-7);
  const Eigen::Matrix2d H = g.hessian(25, 3);
  EXPECT_NEAR(H(0, 1), (g.gradient(25, 3 + e).x() - g.gradient(25, 3 - e).x()) / (2 * e), 1e-6);
  EXPECT_NEAR(H(0, 0), (g.gradient(25 + e, 3).x() - g.gradient(25 - e, 3).x()) / (2 * e), 1e-6);
}

// The grid (and its ground bounds) must give exactly what testing every primitive gives.
void compareWithBruteForce(const std::string& scene_name, int rays) {
  EXPECT_GT(testutil::compareWithBruteForce(loadScene(scene_name), scene_name, rays, 7), rays / 4) << scene_name;
}

TEST(SimScene, GridMatchesBruteForce) {
  for (const auto& name : builtinSceneNames()) compareWithBruteForce(name, 3000);
}

TEST(SimScene, BuiltinScenesEqualTheConfigFiles) {
  ASSERT_EQ(builtinSceneNames().size(), 5u);
  for (const auto& name : builtinSceneNames()) {
    std::ifstream f(test::sourceDir() / "config/scenes" / (name + ".yaml"));
    ASSERT_TRUE(f) << name;
    std::stringstream ss;
    ss << f.rdbuf();
    EXPECT_EQ(ss.str(), builtinSceneYaml(name)) << name << ": regenerate tools/src/sim_scenes_builtin.cpp";
    const SimConfig c = loadScene((test::sourceDir() / "config/scenes" / (name + ".yaml")).string());
    EXPECT_EQ(c.name, name);
    EXPECT_GT(c.geometry.boxes.size() + c.geometry.cylinders.size(), 2u) << name;
    EXPECT_EQ(c.trajectory.phases.front().speed_mps, 0.0) << name;
  }
  EXPECT_EQ(loadScene("slip").wheel.slips.size(), 4u);
  EXPECT_FALSE(loadScene("hills").geometry.ground.hills.empty());
}

TEST(SimScene, ErrorsNameTheKey) {
  const std::string base = builtinSceneYaml("parking_lot");
  auto expectKey = [&](const std::string& from, const std::string& to, const std::string& key) {
    std::string text = base;
    const auto pos = text.find(from);
    ASSERT_NE(pos, std::string::npos) << from;
    text.replace(pos, from.size(), to);
    try {
      parseScene(text, "t.yaml");
      ADD_FAILURE() << "no error for " << to;
    } catch (const SceneError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + key + "'"), std::string::npos) << e.what();
    }
  };
  expectKey("type: car", "type: truck", "objects[0].item.type");
  expectKey("{speed_mps: 0, hold_s: 4}", "{speed_mps: 2, hold_s: 4}", "trajectory.speed");
  expectKey("model: VLP16", "model: OS1", "sensors.lidar.model");
  expectKey("{straight_m: 70}", "{curve: 3}", "trajectory.path[0]");
  expectKey("ticks_per_rev: 96", "ticks_per_rev: -1", "sensors.wheel.ticks_per_rev");
  EXPECT_THROW(loadScene("no_such_scene"), SceneError);
}

}  // namespace
}  // namespace liwo::sim
