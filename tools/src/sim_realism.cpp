#include "liwo/tools/sim_realism.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <unordered_map>

#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_random.hpp"

namespace liwo::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

double drawIn(Rng& rng, const Range& r) {
  return r.lo + (r.hi - r.lo) * rng.uniform();
}
double drawSign(Rng& rng) {
  return rng.uniform() < 0.5 ? -1.0 : 1.0;
}
Eigen::Vector3d drawUnit(Rng& rng) {
  Eigen::Vector3d v(rng.gaussian(), rng.gaussian(), rng.gaussian());
  return v.norm() > 1e-9 ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d::UnitX();
}

// A rotation by an angle drawn from rot_deg about a random axis, and a shift drawn from trans_m in a random
// direction, applied on the IMU side: written = delta * true.
Eigen::Isometry3d perturb(const Eigen::Isometry3d& T, Rng& rng, const Range& rot_deg, const Range& trans_m,
                          double& angle_deg, double& shift_m) {
  angle_deg = drawIn(rng, rot_deg);
  const Eigen::Vector3d axis = drawUnit(rng);
  shift_m = drawIn(rng, trans_m);
  const Eigen::Vector3d dir = drawUnit(rng);
  Eigen::Isometry3d W = T;
  W.linear() = Eigen::AngleAxisd(angle_deg * kDeg, axis).toRotationMatrix() * T.linear();
  W.translation() = T.translation() + shift_m * dir;
  return W;
}

// Only what a vehicle or pedestrian could bump into: primitives reaching down to within 2 m of the ground.
bool standsOnGround(const Ground& g, const Eigen::Vector2d& xy, double z_bottom) {
  return z_bottom - g.height(xy.x(), xy.y()) < 2.0;
}

Box localBox(const Box& parent, const Eigen::Vector3d& local_center, const Eigen::Vector3d& half, double refl) {
  const double c = std::cos(parent.yaw_rad), s = std::sin(parent.yaw_rad);
  Box b;
  b.center = parent.center + Eigen::Vector3d(c * local_center.x() - s * local_center.y(),
                                             s * local_center.x() + c * local_center.y(), local_center.z());
  b.half_m = half;
  b.yaw_rad = parent.yaw_rad;
  b.reflectivity = refl;
  return b;
}

struct PathSample {
  double x, y, psi;
};

// The footprints of what stands on the ground (precomputed: the ground height is not cheap), in a grid of
// kCell cells, each listing the footprints within kReach of it; distances beyond kReach come out as kReach.
class Footprints {
 public:
  static constexpr double kCell = 8.0, kReach = 6.0;

  explicit Footprints(const SceneGeometry& g) { add(g, 0); }
  // Adds the primitives of g from index `from_box` on (boxes), and all new cylinders and spheres.
  void add(const SceneGeometry& g, size_t from_box) {
    for (size_t i = from_box; i < g.boxes.size(); ++i) {
      const Box& b = g.boxes[i];
      if (standsOnGround(g.ground, b.center.head<2>(), b.center.z() - b.half_m.z()))
        insert({b.center.head<2>(), b.half_m.x(), b.half_m.y(), std::cos(b.yaw_rad), std::sin(b.yaw_rad), false,
                tall(g, b.center.head<2>(), b.center.z() + b.half_m.z())});
    }
    for (; cyl_ < g.cylinders.size(); ++cyl_) {
      const Cylinder& c = g.cylinders[cyl_];
      if (standsOnGround(g.ground, c.center, c.z_min_m))
        insert({c.center, c.radius_m, 0, 1, 0, true, tall(g, c.center, c.z_max_m)});
    }
    for (; sph_ < g.spheres.size(); ++sph_) {
      const Sphere& s = g.spheres[sph_];
      if (standsOnGround(g.ground, s.center.head<2>(), s.center.z() - s.radius_m))
        insert({s.center.head<2>(), s.radius_m, 0, 1, 0, true,
                tall(g, s.center.head<2>(), s.center.z() + s.radius_m)});
    }
  }
  // tall_only: only what hides the view (taller than 1 m; not curbs).
  double clearance(const Eigen::Vector2d& xy, bool tall_only = false) const {
    const auto it = cells_.find(key(cellOf(xy.x()), cellOf(xy.y())));
    double d = kReach;
    if (it == cells_.end()) return d;
    for (const uint32_t i : it->second)
      if (!tall_only || fps_[i].tall) d = std::min(d, distance(fps_[i], xy));
    return std::max(d, 0.0);
  }

 private:
  struct Fp {
    Eigen::Vector2d c;
    double hx, hy, cos_yaw, sin_yaw;
    bool round;  // a circle of radius hx
    bool tall;
  };
  static bool tall(const SceneGeometry& g, const Eigen::Vector2d& xy, double z_top) {
    return z_top - g.ground.height(xy.x(), xy.y()) > 1.0;
  }
  static double distance(const Fp& f, const Eigen::Vector2d& xy) {
    const Eigen::Vector2d rel = xy - f.c;
    if (f.round) return rel.norm() - f.hx;
    const double lx = std::max(std::abs(f.cos_yaw * rel.x() + f.sin_yaw * rel.y()) - f.hx, 0.0);
    const double ly = std::max(std::abs(-f.sin_yaw * rel.x() + f.cos_yaw * rel.y()) - f.hy, 0.0);
    return std::sqrt(lx * lx + ly * ly);
  }
  static int64_t cellOf(double v) { return static_cast<int64_t>(std::floor(v / kCell)); }
  static int64_t key(int64_t x, int64_t y) { return x * 1'000'003 + y; }
  void insert(const Fp& f) {
    const double r = std::hypot(f.hx, f.hy) + kReach;
    const auto id = static_cast<uint32_t>(fps_.size());
    fps_.push_back(f);
    for (int64_t y = cellOf(f.c.y() - r); y <= cellOf(f.c.y() + r); ++y)
      for (int64_t x = cellOf(f.c.x() - r); x <= cellOf(f.c.x() + r); ++x) cells_[key(x, y)].push_back(id);
  }
  std::vector<Fp> fps_;
  std::unordered_map<int64_t, std::vector<uint32_t>> cells_;
  size_t cyl_ = 0, sph_ = 0;
};

}  // namespace

double clearance(const SceneGeometry& g, const Eigen::Vector2d& xy) {
  double d = std::numeric_limits<double>::infinity();
  for (const Box& b : g.boxes) {
    if (!standsOnGround(g.ground, b.center.head<2>(), b.center.z() - b.half_m.z())) continue;
    const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
    const Eigen::Vector2d rel = xy - b.center.head<2>();
    const double lx = std::abs(c * rel.x() + s * rel.y()) - b.half_m.x();
    const double ly = std::abs(-s * rel.x() + c * rel.y()) - b.half_m.y();
    d = std::min(d, std::hypot(std::max(lx, 0.0), std::max(ly, 0.0)));
  }
  for (const Cylinder& c : g.cylinders)
    if (standsOnGround(g.ground, c.center, c.z_min_m)) d = std::min(d, (xy - c.center).norm() - c.radius_m);
  for (const Sphere& s : g.spheres)
    if (standsOnGround(g.ground, s.center.head<2>(), s.center.z() - s.radius_m))
      d = std::min(d, (xy - s.center.head<2>()).norm() - s.radius_m);
  return std::max(d, 0.0);
}

RealismConfig hardRealism() {
  RealismConfig r;
  r.enabled = true;
  r.ground_roughness_m = 0.03;
  r.ground_waves = 6;
  r.ground_wavelength_m = {0.5, 5.0};
  r.ride_cutoff_wavelength_m = 3.0;
  r.curb_height_m = 0.15;
  r.curb_offset_m = 5.0;
  r.facade_relief_m = 0.25;
  r.foliage_scatter = true;
  r.foliage_free_path_m = 0.7;
  r.bushes_per_100m = 4.0;
  r.cars_alongside = 2;
  r.cars_oncoming = 4;
  r.pedestrians = 6;
  r.lane_offset_m = 3.5;
  r.alongside_hold_s = {8.0, 15.0};
  r.range_noise_m = 0.025;
  r.dropout_prob = 0.03;
  r.outlier_prob = 0.02;
  r.lidar_rotation_error_deg = {0.3, 0.5};
  r.lidar_translation_error_m = {0.02, 0.03};
  r.imu_mount_rotation_error_deg = {0.3, 0.3};
  r.imu_mount_translation_error_m = {0.01, 0.02};
  r.track_width_error = 0.01;
  r.wheel_radius_error = {0.004, 0.02};
  r.imu_clock_offset_ms = {2.0, 8.0};
  r.acc_vibration_rms_mps2 = 0.5;
  r.gyro_vibration_rms_radps = 0.005;
  r.vibration_band_hz = {10.0, 30.0};
  r.vibration_ref_speed_mps = 8.0;
  return r;
}

RealismDraw drawRealism(SimConfig& cfg, uint64_t seed) {
  RealismDraw out;
  out.T_imu_lidar_written = cfg.lidar.T_imu_lidar;
  out.T_imu_wheel_written = cfg.wheel.T_imu_wheel;
  out.track_width_written_m = cfg.wheel.track_width_m;
  const RealismConfig& r = cfg.realism;
  if (!r.enabled) return out;
  Rng rng(seed, /*stream=*/7);  // a fixed order of draws: the same seed gives the same world

  if (r.ground_roughness_m > 0.0 && r.ground_waves > 0) {
    // Amplitude ~ wavelength (road profiles are rougher at long wavelengths), scaled so |Σ| <= roughness.
    std::vector<RoughWave> waves;
    double sum = 0.0;
    for (int i = 0; i < r.ground_waves; ++i) {
      const double lambda =
          r.ground_wavelength_m.lo * std::pow(r.ground_wavelength_m.hi / r.ground_wavelength_m.lo, rng.uniform());
      const double dir = 2.0 * kPi * rng.uniform();
      RoughWave w;
      w.k_radpm = 2.0 * kPi / lambda * Eigen::Vector2d(std::cos(dir), std::sin(dir));
      w.amplitude_m = lambda;
      w.phase_rad = 2.0 * kPi * rng.uniform();
      sum += lambda;
      waves.push_back(w);
    }
    for (RoughWave& w : waves) w.amplitude_m *= r.ground_roughness_m / sum;
    cfg.geometry.ground.waves.insert(cfg.geometry.ground.waves.end(), waves.begin(), waves.end());
  }
  if (r.range_noise_m >= 0.0) cfg.lidar.range_noise_m = r.range_noise_m;
  if (r.dropout_prob >= 0.0) cfg.lidar.dropout_prob = r.dropout_prob;
  cfg.lidar.outlier_prob = r.outlier_prob;
  if (r.foliage_scatter) cfg.lidar.foliage_free_path_m = r.foliage_free_path_m;
  if (r.wheel_radius_error.hi > 0.0) {
    cfg.wheel.radius_error_left = drawSign(rng) * drawIn(rng, r.wheel_radius_error);
    cfg.wheel.radius_error_right = drawSign(rng) * drawIn(rng, r.wheel_radius_error);
  }
  out.T_imu_lidar_written =
      perturb(cfg.lidar.T_imu_lidar, rng, r.lidar_rotation_error_deg, r.lidar_translation_error_m,
              out.lidar_rotation_error_deg, out.lidar_translation_error_m);
  out.T_imu_wheel_written =
      perturb(cfg.wheel.T_imu_wheel, rng, r.imu_mount_rotation_error_deg, r.imu_mount_translation_error_m,
              out.imu_mount_rotation_error_deg, out.imu_mount_translation_error_m);
  out.track_width_written_m = cfg.wheel.track_width_m * (1.0 + drawSign(rng) * r.track_width_error);
  if (r.imu_clock_offset_ms.hi > 0.0)
    out.imu_clock_offset_ns = std::llround(drawSign(rng) * drawIn(rng, r.imu_clock_offset_ms) * 1e6);
  cfg.imu.acc_vibration_rms_mps2 = r.acc_vibration_rms_mps2;
  cfg.imu.gyro_vibration_rms_radps = r.gyro_vibration_rms_radps;
  cfg.imu.vibration_band_lo_hz = r.vibration_band_hz.lo;
  cfg.imu.vibration_band_hi_hz = r.vibration_band_hz.hi;
  cfg.imu.vibration_ref_speed_mps = r.vibration_ref_speed_mps;
  return out;
}

Ground rideGround(const Ground& g, const RealismConfig& r) {
  Ground ride = g;
  for (RoughWave& w : ride.waves) {
    const double lambda = 2.0 * kPi / w.k_radpm.norm();
    w.amplitude_m /= 1.0 + std::pow(r.ride_cutoff_wavelength_m / lambda, 4);
  }
  return ride;
}

void placeRealismObjects(SimConfig& cfg, const Trajectory& traj, uint64_t seed, RealismDraw& draw) {
  const RealismConfig& r = cfg.realism;
  if (!r.enabled) return;
  Rng rng(seed, /*stream=*/8);
  SceneGeometry& geo = cfg.geometry;
  const double duration = traj.duration();

  // The road: one lap of a loop, else what is driven plus a LiDAR range ahead, sampled every metre.
  const double driven = traj.sample(duration).path_s_m;
  const bool loop = traj.loops() && traj.pathLength() > 0.0;
  const double span = std::min(loop ? traj.pathLength() : driven + 100.0, 5000.0);
  std::vector<PathSample> road;
  for (double s = 0.0; s <= span; s += 1.0) {
    PathSample p{};
    traj.pathPose(s, p.x, p.y, p.psi);
    road.push_back(p);
  }
  auto roadDistance = [&](const Eigen::Vector2d& xy) {
    double d2 = std::numeric_limits<double>::infinity();
    for (const PathSample& p : road) d2 = std::min(d2, (xy - Eigen::Vector2d(p.x, p.y)).squaredNorm());
    return std::sqrt(d2);
  };
  auto beside = [&](double s, double lateral) {  // a point `lateral` m left of the path at arc length s
    double x, y, psi;
    traj.pathPose(s, x, y, psi);
    return Eigen::Vector3d(x - std::sin(psi) * lateral, y + std::cos(psi) * lateral, psi);
  };

  // 2. Facade relief: pillars and floor ledges on the walls of buildings (upright boxes standing on the ground,
  // at least 3 m tall, at most 60 m long: not tunnel walls, cars or curbs).
  if (r.facade_relief_m > 0.0) {
    const size_t n0 = geo.boxes.size();
    for (size_t i = 0; i < n0; ++i) {
      const Box b = geo.boxes[i];
      const double bottom = b.center.z() - b.half_m.z();
      if (b.half_m.z() < 1.5 || b.half_m.x() > 30.0 || b.half_m.y() > 30.0 ||
          std::abs(bottom - geo.ground.height(b.center.x(), b.center.y())) > 0.5)
        continue;
      const double spacing = 3.0 + 2.0 * rng.uniform();
      for (int axis = 0; axis < 2; ++axis)
        for (const double side : {-1.0, 1.0}) {
          const int along = 1 - axis;
          const double len = 2.0 * b.half_m[along];
          const int n = std::max(1, static_cast<int>(std::lround(len / spacing)));
          for (int k = 0; k < n; ++k) {  // pillars, full height
            const double depth = r.facade_relief_m * (0.5 + 0.5 * rng.uniform());
            Eigen::Vector3d c = Eigen::Vector3d::Zero(), h(0, 0, b.half_m.z());
            c[axis] = side * (b.half_m[axis] + 0.5 * depth);
            c[along] = -0.5 * len + len * (k + 0.5) / n;
            h[axis] = 0.5 * depth;
            h[along] = 0.25;
            geo.boxes.push_back(localBox(b, c, h, b.reflectivity * 0.9));
          }
          for (double z = 3.2; z < 2.0 * b.half_m.z() - 0.5; z += 3.2) {  // floor ledges
            const double depth = 0.6 * r.facade_relief_m;
            Eigen::Vector3d c = Eigen::Vector3d::Zero(), h(0, 0, 0.125);
            c[axis] = side * (b.half_m[axis] + 0.5 * depth);
            c.z() = z - b.half_m.z();
            h[axis] = 0.5 * depth;
            h[along] = 0.5 * len;
            geo.boxes.push_back(localBox(b, c, h, b.reflectivity * 1.1));
          }
        }
    }
  }

  Footprints standing(geo);
  // Whether the straight line from the path out to `lateral` crosses nothing standing (no curb or pedestrian
  // behind a tunnel wall or a parked car).
  auto inView = [&](double s, double lateral) {
    for (double l = 0.5; l < std::abs(lateral) - 0.3; l += 0.25)
      if (standing.clearance(beside(s, std::copysign(l, lateral)).head<2>(), true) <= 0.0) return false;
    return true;
  };
  // 1. Curbs along both road edges, where nothing stands and the road does not pass nearer.
  if (r.curb_height_m > 0.0) {
    std::vector<Box> curbs;
    constexpr double kCurbLen = 1.5, kCurbWidth = 0.3, kBelow = 0.3;  // sunk 30 cm: no gap on sloped ground
    for (double s = 0.5 * kCurbLen; s <= span; s += kCurbLen)
      for (const double side : {-1.0, 1.0}) {
        const Eigen::Vector3d p = beside(s, side * (r.curb_offset_m + 0.5 * kCurbWidth));
        const Eigen::Vector2d xy = p.head<2>();
        if (standing.clearance(xy) < 0.9 || roadDistance(xy) < r.curb_offset_m ||
            !inView(s, side * r.curb_offset_m))
          continue;
        const double z = geo.ground.height(xy.x(), xy.y());
        Box c;
        c.center = Eigen::Vector3d(xy.x(), xy.y(), z + 0.5 * (r.curb_height_m - kBelow));
        c.half_m = Eigen::Vector3d(0.5 * kCurbLen + 0.05, 0.5 * kCurbWidth, 0.5 * (r.curb_height_m + kBelow));
        c.yaw_rad = p.z();
        c.reflectivity = 0.35;
        curbs.push_back(c);
      }
    const size_t first = geo.boxes.size();
    geo.boxes.insert(geo.boxes.end(), curbs.begin(), curbs.end());
    standing.add(geo, first);
  }

  // 3. Bushes and hedges (rows of overlapping crowns) beyond the curbs.
  const int bushes = static_cast<int>(std::lround(r.bushes_per_100m * span / 100.0));
  for (int i = 0; i < bushes; ++i) {
    const double s = span * rng.uniform(), side = drawSign(rng);
    const double off = r.curb_offset_m + 2.5 + 2.5 * rng.uniform();
    const double radius = 0.5 + 0.4 * rng.uniform();
    const int count = rng.uniform() < 0.3 ? 5 : 1;  // a hedge or a single bush
    std::vector<Sphere> parts;
    bool ok = true;
    for (int k = 0; k < count && ok; ++k) {
      const Eigen::Vector2d xy = beside(s + 0.8 * radius * k, side * off).head<2>();
      ok = standing.clearance(xy) > radius + 0.2 && roadDistance(xy) > r.curb_offset_m + 1.0 + radius &&
           inView(s + 0.8 * radius * k, side * (off - radius));
      parts.push_back(
          {Eigen::Vector3d(xy.x(), xy.y(), geo.ground.height(xy.x(), xy.y()) + 0.6 * radius), radius, 0.25, true});
    }
    if (ok) {
      geo.spheres.insert(geo.spheres.end(), parts.begin(), parts.end());
      standing.add(geo, geo.boxes.size());
    }
  }

  // 4. Movers, sampled every 50 ms. A mover whose footprint would touch a standing object is moved to another
  // lateral offset, or left out.
  constexpr double kDt = 0.05;
  const int n_keys = static_cast<int>(std::ceil(duration / kDt)) + 2;
  std::vector<double> ego_s(static_cast<size_t>(n_keys));
  for (int k = 0; k < n_keys; ++k) ego_s[static_cast<size_t>(k)] = traj.sample(k * kDt).path_s_m;
  const double start_hold = cfg.trajectory.phases.front().hold_s;
  const Eigen::Vector3d car_half(2.25, 0.9, 0.75), person_half(0.25, 0.2, 0.875);

  // path_s(k) gives the mover's arc length at key k (NaN: absent); heading_flip: faces against the path.
  auto addMover = [&](const Eigen::Vector3d& half, double refl, const std::vector<double>& offsets, auto&& path_s,
                      bool heading_flip) {
    for (const double lateral : offsets) {
      Mover m;
      m.half_m = half;
      m.reflectivity = refl;
      m.t0_s = 0.0;
      m.dt_s = kDt;
      m.poses.resize(static_cast<size_t>(n_keys));
      bool free = true, any = false;
      for (int k = 0; k < n_keys && free; ++k) {
        double s = path_s(k);
        if (std::isnan(s)) continue;
        if (loop) s = std::fmod(std::fmod(s, traj.pathLength()) + traj.pathLength(), traj.pathLength());
        if (!loop && (s < 0.0 || s > span)) continue;
        const Eigen::Vector3d p = beside(s, lateral);
        const double yaw = p.z() + (heading_flip ? kPi : 0.0);
        const Eigen::Vector2d fwd(std::cos(yaw), std::sin(yaw));
        if (k % 2 == 0)  // footprint as three circles along its length, checked every 0.1 s
          for (const double f : {-1.0, 0.0, 1.0})
            if (standing.clearance(p.head<2>() + f * (half.x() - half.y()) * fwd) < half.y() + 0.1) free = false;
        if (k % 20 == 0 && !inView(s, lateral - std::copysign(half.y(), lateral))) free = false;  // every 1 s
        m.poses[static_cast<size_t>(k)] = {p.x(), p.y(), geo.ground.height(p.x(), p.y()) + half.z(), yaw, true};
        any = true;
      }
      if (free && any) {
        draw.movers.push_back(std::move(m));
        return;
      }
    }
  };
  const double lane = r.lane_offset_m;
  const std::vector<double> lanes = {lane, 0.85 * lane, std::max(2.6, 0.75 * lane)};

  // Cars beside the ego vehicle, one lane to the right: come up from 30 m behind, keep pace (drifting from 2 m
  // behind to 2 m ahead) for the hold, then pull away ahead and leave. Never slower than the ego vehicle.
  double t_next = start_hold + 1.0 + 4.0 * rng.uniform();
  for (int i = 0; i < r.cars_alongside; ++i) {
    const double t_a = t_next, ramp = 8.0, hold = drawIn(rng, r.alongside_hold_s), far = 30.0;
    t_next = t_a + ramp + hold + 1.0 + 3.0 * rng.uniform();
    auto smooth = [](double u) { return u * u * u * (10.0 + u * (-15.0 + 6.0 * u)); };
    auto s_of = [&, t_a, ramp, hold, far](int k) {
      const double tau = k * kDt - t_a;
      double ds;
      if (tau < 0.0 || tau > 2.0 * ramp + hold) return std::numeric_limits<double>::quiet_NaN();
      if (tau < ramp)
        ds = -far + (far - 2.0) * smooth(tau / ramp);
      else if (tau < ramp + hold)
        ds = -2.0 + 4.0 * (tau - ramp) / hold;
      else
        ds = 2.0 + (far - 2.0) * smooth((tau - ramp - hold) / ramp);
      return ego_s[static_cast<size_t>(k)] + ds;
    };
    std::vector<double> right;
    for (const double l : lanes) right.push_back(-l);
    addMover(car_half, 0.7, right, s_of, false);
  }
  // Oncoming cars, one lane to the left, all at one speed (so they never meet each other).
  const double v_on = 5.0 + 5.0 * rng.uniform();
  for (int i = 0; i < r.cars_oncoming; ++i) {
    const double s0 = span * (i + 0.2 + 0.6 * rng.uniform()) / std::max(1, r.cars_oncoming);
    addMover(
        car_half, 0.7, lanes, [&, s0](int k) { return s0 - v_on * k * kDt; }, true);
  }
  // Pedestrians walking along the sidewalks beyond the curbs.
  for (int i = 0; i < r.pedestrians; ++i) {
    const double s0 = span * rng.uniform(), dir = drawSign(rng), v = 1.1 + 0.5 * rng.uniform();
    const double side = drawSign(rng), off = r.curb_offset_m + 1.2 + 0.8 * (rng.uniform() - 0.5);
    addMover(
        person_half, 0.4, {side * off, side * (off + 1.0), side * (off - 0.5), side * (off + 2.0)},
        [&, s0, dir, v](int k) { return s0 + dir * v * k * kDt; }, dir < 0);
  }
}

}  // namespace liwo::sim
