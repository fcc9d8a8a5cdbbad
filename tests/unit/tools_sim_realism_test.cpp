// The hard world (liwo-sim --hard): each realism item really happens, is drawn per seed, and stays physically
// sane (the ray caster still agrees with brute force, the vehicle's motion stays consistent with its IMU).
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "liwo/core/so3.hpp"
#include "liwo/drivers/imu_datagram.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_imu.hpp"
#include "liwo/tools/sim_lidar.hpp"
#include "liwo/tools/sim_random.hpp"
#include "liwo/tools/sim_realism.hpp"
#include "liwo/tools/sim_recorder.hpp"
#include "test_data.hpp"
#include "tools_sim_test_util.hpp"

namespace liwo::sim {
namespace {

namespace fs = std::filesystem;

// Removes this process's recordings when the tests end.
struct RemoveRecordings : ::testing::Environment {
  void TearDown() override {
    const std::string prefix = "liwo_sim_realism_test_" + std::to_string(::getpid());
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(fs::temp_directory_path(), ec))
      if (e.path().filename().string().rfind(prefix, 0) == 0) fs::remove_all(e.path(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const kRemoveRecordings =
    ::testing::AddGlobalTestEnvironment(new RemoveRecordings);

// The hard world of a scene as runSimulation builds it.
struct HardWorld {
  SimConfig cfg;
  RealismDraw draw;
  Trajectory traj;
};
HardWorld buildHard(const std::string& scene, uint64_t seed, double duration) {
  SimConfig cfg = loadScene(scene, /*hard=*/true);
  RealismDraw draw = drawRealism(cfg, seed);
  Trajectory traj(cfg.trajectory, rideGround(cfg.geometry.ground, cfg.realism), duration);
  placeRealismObjects(cfg, traj, seed, draw);
  return {std::move(cfg), std::move(draw), std::move(traj)};
}

double angleDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return so3::log(a.linear().transpose() * b.linear()).norm() * 180.0 / M_PI;
}

TEST(SimRealism, OffByDefaultAndTheHardBlockParses) {
  for (const auto& name : builtinSceneNames()) {
    EXPECT_FALSE(loadScene(name).realism.enabled) << name;
    EXPECT_TRUE(loadScene(name, true).realism.enabled) << name;
  }
  std::string text =
      builtinSceneYaml("urban_loop") + "realism: {preset: hard, cars_alongside: 1, curb_height_m: 0}\n";
  const SimConfig c = parseScene(text, "t.yaml");
  EXPECT_TRUE(c.realism.enabled);
  EXPECT_EQ(c.realism.cars_alongside, 1);
  EXPECT_EQ(c.realism.curb_height_m, 0.0);
  EXPECT_EQ(c.realism.pedestrians, hardRealism().pedestrians);
  // A block without a preset starts from nothing: only what it names.
  const SimConfig d = parseScene(builtinSceneYaml("urban_loop") + "realism: {imu_clock_offset_ms: [2, 3]}\n", "t");
  EXPECT_TRUE(d.realism.enabled);
  EXPECT_EQ(d.realism.cars_alongside, 0);
  EXPECT_EQ(d.realism.imu_clock_offset_ms.hi, 3.0);
  try {
    parseScene(builtinSceneYaml("urban_loop") + "realism: {preset: hard, cars_sideways: 1}\n", "t.yaml");
    ADD_FAILURE() << "no error for an unknown key";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("'realism.cars_sideways'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseScene(builtinSceneYaml("urban_loop") + "realism: {wheel_radius_error: [0.02, 0.01]}\n", "t"),
               SceneError);
}

// 1. Rough ground: heights vary at the cm level, the derivatives agree with the heights, the ray caster finds
// the rough surface, and the vehicle rides on a (suspension-filtered) part of it.
TEST(SimRealism, GroundIsRoughAtTheCentimetreLevel) {
  const HardWorld w = buildHard("urban_loop", 1, 30.0);
  const Ground& g = w.cfg.geometry.ground;
  ASSERT_EQ(g.waves.size(), 6u);
  EXPECT_NEAR(g.roughAmplitude(), 0.03, 1e-9);
  double lo = 1e9, hi = -1e9;
  for (double x = 0; x < 20; x += 0.05) {
    const double r = g.height(x, 1.0) - (g.z0_m + g.slope.dot(Eigen::Vector2d(x, 1.0)));
    lo = std::min(lo, r);
    hi = std::max(hi, r);
    EXPECT_LE(std::abs(r), 0.03 + 1e-9);
  }
  EXPECT_GT(hi - lo, 0.015) << "the ground should vary by cm";
  const double e = 1e-5;
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(3.3, 1.7), Eigen::Vector2d(40.1, -2.2)}) {
    const Eigen::Vector2d gr = g.gradient(p.x(), p.y());
    EXPECT_NEAR(gr.x(), (g.height(p.x() + e, p.y()) - g.height(p.x() - e, p.y())) / (2 * e), 1e-6);
    EXPECT_NEAR(gr.y(), (g.height(p.x(), p.y() + e) - g.height(p.x(), p.y() - e)) / (2 * e), 1e-6);
    const Eigen::Matrix2d H = g.hessian(p.x(), p.y());
    EXPECT_NEAR(H(0, 0), (g.gradient(p.x() + e, p.y()).x() - g.gradient(p.x() - e, p.y()).x()) / (2 * e), 1e-4);
    EXPECT_NEAR(H(0, 1), (g.gradient(p.x(), p.y() + e).x() - g.gradient(p.x(), p.y() - e).x()) / (2 * e), 1e-4);
  }
  // Ray hits lie on the rough surface, and no earlier point of the ray is below it (steep and grazing rays).
  Rng rng(3);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d o(100 * rng.uniform(), 100 * rng.uniform(), 1.8);
    const double el = -(0.5 + 30.0 * rng.uniform()) * M_PI / 180.0, az = 2 * M_PI * rng.uniform();
    const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const auto h = intersectGround(g, o, d, 0, 150);
    if (!h) continue;
    const Eigen::Vector3d p = o + h->range_m * d;
    ASSERT_NEAR(p.z(), g.height(p.x(), p.y()), 1e-3) << i;
    for (double t = 0; t < h->range_m - 0.01; t += 0.01) {
      const Eigen::Vector3d q = o + t * d;
      ASSERT_GT(q.z(), g.height(q.x(), q.y())) << i << " t " << t;
    }
  }
  // The body follows the ride surface: its height above the smooth plane varies by mm, and its acceleration
  // is the derivative of its velocity (so the IMU stays consistent with the ground truth).
  double zlo = 1e9, zhi = -1e9, worst = 0.0, max_az = 0.0;
  for (double t = 5.0; t < 25.0; t += 0.01) {
    const TrajectorySample s = w.traj.sample(t);
    const double dz = s.p.z() - (g.z0_m + g.slope.dot(s.p.head<2>())) - w.cfg.trajectory.imu_height_m;
    zlo = std::min(zlo, dz);
    zhi = std::max(zhi, dz);
    const double h = 1e-4;
    const Eigen::Vector3d a_fd = (w.traj.sample(t + h).v - w.traj.sample(t - h).v) / (2 * h);
    worst = std::max(worst, (a_fd - s.a).norm());
    max_az = std::max(max_az, std::abs(s.a.z()));
  }
  EXPECT_GT(zhi - zlo, 0.002);
  EXPECT_LT(worst, 1e-3);
  EXPECT_LT(max_az, 4.0) << "the suspension should keep the ride physically sane";
}

// 1-3. Curbs along the road, relief on the facades, bushes beside the road.
TEST(SimRealism, CurbsReliefAndBushesArePlaced) {
  const SimConfig plain = loadScene("urban_loop");
  const HardWorld w = buildHard("urban_loop", 1, 30.0);
  int curbs = 0, relief = 0;
  for (size_t i = plain.geometry.boxes.size(); i < w.cfg.geometry.boxes.size(); ++i) {
    const Box& b = w.cfg.geometry.boxes[i];
    const double top = b.center.z() + b.half_m.z() - w.cfg.geometry.ground.height(b.center.x(), b.center.y());
    if (std::abs(top - 0.15) < 0.08 && b.half_m.y() < 0.2)
      ++curbs;
    else
      ++relief;
  }
  EXPECT_GT(curbs, 300);   // 2 x 560 m of road, 1.5 m pieces, some left out beside parked cars or poles
  EXPECT_GT(relief, 500);  // pillars and ledges
  EXPECT_GT(w.cfg.geometry.spheres.size(), plain.geometry.spheres.size() + 10);
  // Curbs leave the road free: none is nearer than 5 m to the path.
  for (double s = 0; s < 560; s += 2.0) {
    double x, y, psi;
    w.traj.pathPose(s, x, y, psi);
    for (size_t i = plain.geometry.boxes.size(); i < w.cfg.geometry.boxes.size(); ++i) {
      const Box& b = w.cfg.geometry.boxes[i];
      if (b.half_m.z() > 0.3) continue;
      ASSERT_GT((b.center.head<2>() - Eigen::Vector2d(x, y)).norm(), 4.9);
    }
  }
  // The same seed gives the same world, another seed another.
  const HardWorld again = buildHard("urban_loop", 1, 30.0), other = buildHard("urban_loop", 2, 30.0);
  EXPECT_EQ(again.cfg.geometry.boxes.size(), w.cfg.geometry.boxes.size());
  EXPECT_EQ(again.cfg.geometry.ground.waves[0].phase_rad, w.cfg.geometry.ground.waves[0].phase_rad);
  EXPECT_NE(other.cfg.geometry.ground.waves[0].phase_rad, w.cfg.geometry.ground.waves[0].phase_rad);
}

// The grid (with the hard world's extra primitives and rough ground) still gives what brute force gives.
TEST(SimRealism, HardGridMatchesBruteForce) {
  for (const std::string name : {"urban_loop", "hills", "parking_lot"}) {
    const HardWorld w = buildHard(name, 4, 20.0);
    const int hits = testutil::compareWithBruteForce(w.cfg, name, 1500, 9);
    EXPECT_GT(hits, 300) << name;
  }
}

// 4. Movers: a car drives beside the ego vehicle for seconds (same direction, similar speed, a lane to the
// side), its returns move between sweeps, and the caster finds it at the ray's time.
TEST(SimRealism, CarsDriveAlongsideAndMove) {
  const HardWorld w = buildHard("urban_loop", 1, 60.0);
  ASSERT_GE(w.draw.movers.size(), 5u);
  const Mover& car = w.draw.movers.front();  // the first alongside car
  double alongside_s = 0.0;
  for (double t = 0.0; t < 60.0; t += 0.1) {
    const auto b = car.at(t);
    if (!b) continue;
    const TrajectorySample s = w.traj.sample(t);
    const Eigen::Vector3d rel = s.R.transpose() * (b->center - s.p);
    const auto b2 = car.at(t + 0.1);
    if (!b2) continue;
    const double car_speed = (b2->center - b->center).norm() / 0.1;
    if (std::abs(rel.x()) < 4.0 && std::abs(rel.y()) > 2.4 && std::abs(rel.y()) < 4.0 && s.speed_mps > 3.0 &&
        std::abs(car_speed - s.speed_mps) < 1.5)
      alongside_s += 0.1;
  }
  EXPECT_GT(alongside_s, 5.0) << "a car should keep pace beside the ego vehicle for seconds";

  // Five sweeps later a ray straight down onto its roof misses it (it drove on); the caster uses the ray's time.
  Scene scene(w.cfg.geometry);
  scene.setMovers(w.draw.movers);
  int moved = 0, checked = 0;
  for (double t = 10.0; t < 50.0; t += 1.0) {
    const auto b = car.at(t);
    const auto b1 = car.at(t + 0.5);
    if (!b || !b1) continue;
    const Eigen::Vector3d o = b->center + Eigen::Vector3d(0, 0, 20.0);
    scene.setTime(t);
    const auto h0 = scene.cast(o, -Eigen::Vector3d::UnitZ(), 0, 100);
    ASSERT_TRUE(h0);
    EXPECT_NEAR(h0->range_m, 20.0 - b->half_m.z(), 1e-6);
    scene.setTime(t + 0.5);
    const auto h1 = scene.cast(o, -Eigen::Vector3d::UnitZ(), 0, 100);
    ASSERT_TRUE(h1);
    ++checked;
    const bool car_moved = (b1->center - b->center).head<2>().norm() > 2.5;
    if (car_moved) {
      EXPECT_GT(h1->range_m, h0->range_m + 1.0) << t;
      ++moved;
    }
  }
  EXPECT_GT(checked, 5);
  EXPECT_GT(moved, checked / 2);
  // Movers stand on the ground and never overlap a standing object.
  for (const Mover& m : w.draw.movers)
    for (double t = 0.0; t < 60.0; t += 0.5)
      if (const auto b = m.at(t)) {
        EXPECT_NEAR(b->center.z() - b->half_m.z(), w.cfg.geometry.ground.height(b->center.x(), b->center.y()),
                    1e-6);
        EXPECT_GT(clearance(w.cfg.geometry, b->center.head<2>()), b->half_m.y());
      }
}

// A VLP-16 standing 10 m in front of a crown (or a wall), 50 m above the ground (kept out of the beams): the
// ranges of the beams at it (elevation +-1 deg, azimuth within 3 deg), over sweeps.
constexpr double kUp = 50.5;
std::vector<double> rangesAhead(LidarSimConfig lc, const SceneGeometry& g, int sweeps) {
  lc.T_imu_lidar = Eigen::Isometry3d::Identity();
  lc.T_imu_lidar.translation().z() = kUp - 0.5;
  TrajectorySpec ts;
  ts.phases = {{0.0, 100.0}};
  const Trajectory traj(ts, g.ground, 10.0);
  Scene scene(g);
  LidarSimulator lidar(lc, scene, traj, 5);
  std::vector<double> out;
  const int packets = static_cast<int>(sweeps * 0.1 / (lidar.packetPeriodNs() * 1e-9));
  for (int p = 0; p < packets; ++p) {
    const LidarPacket& lp = lidar.nextPacket();
    for (const auto& seq : lp.sequences) {
      const double az = std::fmod(seq.azimuth_deg + 360.0, 360.0);
      if (az > 3.0 && az < 357.0) continue;
      for (int l = 0; l < 16; ++l) {
        const Eigen::Vector3d d = lidar.laserDirection(l, seq.azimuth_deg);
        if (std::abs(d.z()) < 0.02 && seq.range_m[l] > 0.f) out.push_back(seq.range_m[l]);  // lasers at +-1 deg
      }
    }
  }
  return out;
}

double stddev(const std::vector<double>& v) {
  double m = 0, q = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  for (double x : v) q += (x - m) * (x - m);
  return std::sqrt(q / static_cast<double>(v.size()));
}

// 3. Foliage scatters: a crown returns from a different depth inside it every firing.
TEST(SimRealism, FoliageDepthVaries) {
  SceneGeometry g;
  g.spheres.push_back({Eigen::Vector3d(10.0, 0.0, kUp), 2.0, 0.3, true});
  LidarSimConfig lc;
  lc.range_noise_m = 0.0;
  lc.dropout_prob = 0.0;
  const std::vector<double> solid = rangesAhead(lc, g, 5);
  ASSERT_GT(solid.size(), 20u);
  EXPECT_LT(stddev(solid), 0.05);  // a stable sphere surface (its curvature over +-3 deg: a few cm)
  lc.foliage_free_path_m = 0.7;
  const std::vector<double> leaves = rangesAhead(lc, g, 5);
  ASSERT_GT(leaves.size(), 20u);
  EXPECT_GT(stddev(leaves), 0.2);
  for (double r : leaves) {
    EXPECT_GE(r, 8.0 - 1e-3);
    EXPECT_LE(r, 12.0 + 1e-3);
  }
}

// 5. Outliers: a few percent of returns come from in front of the surface; range noise as configured.
TEST(SimRealism, LidarNoiseDropoutsAndOutliers) {
  const SimConfig hard = buildHard("urban_loop", 1, 5.0).cfg;
  EXPECT_EQ(hard.lidar.range_noise_m, 0.025);
  EXPECT_EQ(hard.lidar.dropout_prob, 0.03);
  EXPECT_EQ(hard.lidar.outlier_prob, 0.02);
  SceneGeometry g;
  g.boxes.push_back({Eigen::Vector3d(10.5, 0, kUp), Eigen::Vector3d(0.5, 20, 20), 0.0, 0.5});  // a wall at 10 m
  LidarSimConfig lc = hard.lidar;
  lc.model = velodyne::Model::VLP16;
  lc.mode = velodyne::ReturnMode::Strongest;
  const std::vector<double> r = rangesAhead(lc, g, 200);
  ASSERT_GT(r.size(), 1000u);
  int outliers = 0;
  std::vector<double> good;
  for (double x : r)
    if (x < 9.8)
      ++outliers;
    else
      good.push_back(x - 10.0);
  const double frac = static_cast<double>(outliers) / static_cast<double>(r.size());
  EXPECT_GT(frac, 0.01);
  EXPECT_LT(frac, 0.04);
  EXPECT_NEAR(stddev(good), 0.025, 0.006);
}

fs::path simulateHard(const std::string& scene, uint64_t seed, double duration, const std::string& tag,
                      bool lidar = false) {
  const fs::path dir = fs::temp_directory_path() / ("liwo_sim_realism_test_" + std::to_string(::getpid()) + tag);
  fs::remove_all(dir);
  SimOptions o;
  o.seed = seed;
  o.duration_s = duration;
  o.out_dir = dir;
  o.dbc_path = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
  o.lidar = lidar;
  o.generator = "test";
  runSimulation(loadScene(scene, true), o);
  return dir;
}

using testutil::slurp;

// The hard world is drawn from the seed: the same seed gives the same bytes, another seed other bytes.
TEST(SimRealism, SameSeedSameHardWorld) {
  const fs::path a = simulateHard("urban_loop", 3, 1.5, "_same_a", true);
  const fs::path b = simulateHard("urban_loop", 3, 1.5, "_same_b", true);
  const fs::path c = simulateHard("urban_loop", 4, 1.5, "_same_c", true);
  for (const char* f : {"lidar_imu.pcap", "wheels.log", "manifest.yaml", "ground_truth.tum", "sim_truth.yaml"}) {
    EXPECT_GT(slurp(a / f).size(), 100u) << f;
    EXPECT_TRUE(slurp(a / f) == slurp(b / f)) << f;
  }
  EXPECT_FALSE(slurp(a / "lidar_imu.pcap") == slurp(c / "lidar_imu.pcap"));
  EXPECT_FALSE(slurp(a / "manifest.yaml") == slurp(c / "manifest.yaml"));
}

// 6. The manifest's calibration is off the truth by what was drawn; sim_truth.yaml tells both.
TEST(SimRealism, ManifestCalibrationIsSlightlyWrong) {
  for (const uint64_t seed : {1u, 2u, 3u}) {
    const fs::path dir = simulateHard("urban_loop", seed, 2.0, "_calib" + std::to_string(seed));
    const RecordingManifest m = loadManifest(dir);
    const SimConfig truth = loadScene("urban_loop");
    const double rot = angleDeg(m.lidar.T_imu_lidar, truth.lidar.T_imu_lidar);
    const double shift = (m.lidar.T_imu_lidar.translation() - truth.lidar.T_imu_lidar.translation()).norm();
    EXPECT_GE(rot, 0.3 - 1e-6);
    EXPECT_LE(rot, 0.5 + 1e-6);
    EXPECT_GE(shift, 0.02 - 1e-6);
    EXPECT_LE(shift, 0.03 + 1e-6);
    EXPECT_NEAR(angleDeg(m.wheel.T_imu_wheel, truth.wheel.T_imu_wheel), 0.3, 1e-4);
    const double wshift = (m.wheel.T_imu_wheel.translation() - truth.wheel.T_imu_wheel.translation()).norm();
    EXPECT_GE(wshift, 0.01 - 1e-6);
    EXPECT_LE(wshift, 0.02 + 1e-6);
    EXPECT_NEAR(std::abs(m.wheel.track_width_m / truth.wheel.track_width_m - 1.0), 0.01, 1e-9);
    EXPECT_EQ(m.wheel.diameter_left_m, truth.wheel.diameter_m);  // nominal: the true radii are off
    // sim_truth.yaml beside the manifest: the truth, the written values and the errors.
    std::ifstream f(dir / "sim_truth.yaml");
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string text = ss.str();
    for (const char* key :
         {"true:", "written:", "errors:", "lidar_rotation_deg:", "radius_left:", "imu_clock_offset_ns:"})
      EXPECT_NE(text.find(key), std::string::npos) << key;
    SimConfig c = loadScene("urban_loop", true);
    const RealismDraw d = drawRealism(c, seed);
    EXPECT_NEAR(d.lidar_rotation_error_deg, rot, 1e-4);
    EXPECT_GE(std::abs(c.wheel.radius_error_left), 0.004);
    EXPECT_LE(std::abs(c.wheel.radius_error_left), 0.02);
    EXPECT_GE(std::abs(c.wheel.radius_error_right), 0.004);
    EXPECT_LE(std::abs(c.wheel.radius_error_right), 0.02);
    EXPECT_NE(text.find(fmt::format("radius_left: {:.5f}", c.wheel.radius_error_left)), std::string::npos) << text;
  }
}

// 7. The IMU's clock: its stamps are the capture time shifted by the drawn offset (2-8 ms, either sign).
TEST(SimRealism, ImuStampsAreOffset) {
  std::set<bool> signs;
  for (const uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const fs::path dir = simulateHard("urban_loop", seed, 1.0, "_clock" + std::to_string(seed));
    pcap::PcapReader reader;
    ASSERT_TRUE(reader.open((dir / "lidar_imu.pcap").string()));
    pcap::UdpDatagram dg;
    int n = 0;
    int64_t offset = 0;
    while (reader.next(dg) == pcap::ReadStatus::Datagram) {
      const auto d = decodeImuDatagram(dg.payload);
      ASSERT_TRUE(d);
      if (n == 0) offset = d->t_ns - dg.t_ns;
      EXPECT_EQ(d->t_ns - dg.t_ns, offset);
      ++n;
    }
    EXPECT_GT(n, 150);
    EXPECT_GE(std::abs(offset), 2'000'000);
    EXPECT_LE(std::abs(offset), 8'000'000);
    signs.insert(offset > 0);
  }
  EXPECT_EQ(signs.size(), 2u) << "the offset's sign is drawn too";
}

// 8. Vibration: zero at standstill, 0.2-1 m/s^2 rms at 10-30 Hz while moving, growing with speed.
TEST(SimRealism, VibrationOnlyWhileMoving) {
  SimConfig c = loadScene("urban_loop", true);
  drawRealism(c, 1);
  ImuSimConfig ic = c.imu;
  ic.noise = false;
  const ImuSimulator imu(ic, c.gravity_mps2, 1);
  Eigen::Vector3d a, w;
  for (double t = 0; t < 2; t += 0.005) {
    imu.vibration(t, 0.0, a, w);
    ASSERT_EQ(a.norm() + w.norm(), 0.0);
  }
  double acc2 = 0, gyro2 = 0, slow2 = 0, mean_z = 0;
  int n = 0, crossings = 0;
  double prev = 0;
  for (double t = 0; t < 20; t += 0.001) {
    imu.vibration(t, 8.0, a, w);
    acc2 += a.squaredNorm();
    gyro2 += w.squaredNorm();
    mean_z += a.z();
    if (n > 0 && (a.z() > 0) != (prev > 0)) ++crossings;
    prev = a.z();
    Eigen::Vector3d a2, w2;
    imu.vibration(t, 2.0, a2, w2);
    slow2 += a2.squaredNorm();
    ++n;
  }
  const double rms = std::sqrt(acc2 / n);
  EXPECT_GT(rms, 0.2 * std::sqrt(3.0) * 0.8);
  EXPECT_LT(rms, 1.0 * std::sqrt(3.0));
  EXPECT_GT(std::sqrt(gyro2 / n), 1e-3);
  EXPECT_LT(std::abs(mean_z / n), 0.05);
  EXPECT_LT(std::sqrt(slow2 / n), 0.5 * rms);
  const double f_mean = crossings / 2.0 / 20.0;  // zero crossings of the sum of tones
  EXPECT_GT(f_mean, 10.0);
  EXPECT_LT(f_mean, 30.0);
  // And in a recording: the standstill's IMU samples are exact (no vibration), the moving ones are not.
  ImuSimulator rec(ic, c.gravity_mps2, 1);
  const Trajectory traj(c.trajectory, c.geometry.ground, 12.0);
  const TrajectorySample still = traj.sample(1.0), moving = traj.sample(11.0);
  ASSERT_EQ(still.speed_mps, 0.0);
  ASSERT_GT(moving.speed_mps, 3.0);
  const ImuSample ms = rec.measure(still, 0);
  EXPECT_LT((ms.acc_mps2 - (still.R.transpose() * (still.a - c.gravity_mps2) + rec.accBias())).norm(), 1e-12);
  const ImuSample mm = rec.measure(moving, 0);
  EXPECT_GT((mm.acc_mps2 - (moving.R.transpose() * (moving.a - c.gravity_mps2) + rec.accBias())).norm(), 1e-3);
}

}  // namespace
}  // namespace liwo::sim
