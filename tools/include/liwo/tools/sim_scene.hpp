#pragma once
// The simulator's world: an analytic ground (plane + Gaussian hills) and boxes, vertical cylinders and spheres,
// with a uniform XY grid over the primitives so that a ray tests only the cells it crosses.
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

namespace liwo::sim {

struct Hill {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double height_m = 0.0;
  double sigma_m = 1.0;
};

// Road roughness: one plane wave a sin(k · xy + phase) (the hard world sums a few, wavelengths 0.5-5 m).
struct RoughWave {
  Eigen::Vector2d k_radpm = Eigen::Vector2d::Zero();  // wave vector, |k| = 2 pi / wavelength
  double amplitude_m = 0.0;
  double phase_rad = 0.0;
};

// z = z0 + slope · xy + Σ hills + Σ waves; smooth, with analytic gradient and Hessian (the vehicle rides on it).
struct Ground {
  double z0_m = 0.0;
  Eigen::Vector2d slope = Eigen::Vector2d::Zero();
  std::vector<Hill> hills;
  std::vector<RoughWave> waves;
  double reflectivity = 0.2;

  double height(double x, double y) const;
  Eigen::Vector2d gradient(double x, double y) const;
  Eigen::Matrix2d hessian(double x, double y) const;
  // Upper bound of |gradient| anywhere (for safe ray marching).
  double maxSlope() const;
  // Upper bound of |Σ waves| (the rough band around the smooth ground).
  double roughAmplitude() const;
};

// A box standing upright, rotated by yaw about z.
struct Box {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_m = Eigen::Vector3d::Ones();
  double yaw_rad = 0.0;
  double reflectivity = 0.5;
};

// A vertical cylinder with flat caps.
struct Cylinder {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double z_min_m = 0.0;
  double z_max_m = 1.0;
  double radius_m = 0.1;
  double reflectivity = 0.5;
};

struct Sphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius_m = 1.0;
  double reflectivity = 0.3;
  bool foliage = false;  // partly see-through: may give a second (last) return behind it
};

struct Hit {
  double range_m = 0.0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, facing the ray
  double reflectivity = 0.0;
  bool foliage = false;
  double chord_m = 0.0;  // length of the ray inside the primitive (spheres: for scattering foliage)
};

// A primitive moving during the drive (cars, pedestrians): a box whose pose is sampled every dt_s from t0_s
// and interpolated linearly; outside the samples, or where a sample is absent, it is not in the scene.
struct MoverPose {
  double x = 0.0, y = 0.0, z = 0.0, yaw_rad = 0.0;  // box centre
  bool present = false;
};
struct Mover {
  Eigen::Vector3d half_m = Eigen::Vector3d::Ones();
  double reflectivity = 0.7;
  double t0_s = 0.0;
  double dt_s = 0.05;
  std::vector<MoverPose> poses;
  // The box at time t (nullopt: not in the scene then).
  std::optional<Box> at(double t_s) const;
};

struct SceneGeometry {
  Ground ground;
  std::vector<Box> boxes;
  std::vector<Cylinder> cylinders;
  std::vector<Sphere> spheres;
};

// Analytic intersections; each returns the ray parameter t in (t_min, t_max) of the first hit (dir unit length).
std::optional<Hit> intersectBox(const Box& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                                double t_max);
// The same with the box's cos(yaw), sin(yaw) given (the scene keeps them per box).
std::optional<Hit> intersectBoxCS(const Box& b, double cos_yaw, double sin_yaw, const Eigen::Vector3d& o,
                                  const Eigen::Vector3d& d, double t_min, double t_max);
std::optional<Hit> intersectCylinder(const Cylinder& c, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                     double t_min, double t_max);
std::optional<Hit> intersectSphere(const Sphere& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   double t_min, double t_max);
std::optional<Hit> intersectGround(const Ground& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   double t_min, double t_max);

// The first ground crossing of the ray in [t_a, t_b] (t_a if the ray starts at or below the ground).
// max_slope: a bound of |gradient| along that part of the ray (default: the global Ground::maxSlope()).
std::optional<double> marchGround(const Ground& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_a,
                                  double t_b, double max_slope = -1.0);

// The scene with its acceleration grid. Not thread-safe (per-ray mailbox stamps); use one per thread.
class Scene {
 public:
  explicit Scene(SceneGeometry geometry, double cell_m = 4.0);

  // First hit of the ray o + t d, t in (t_min, t_max).
  std::optional<Hit> cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min, double t_max);

  // Moving primitives: tested apart from the static grid, at the time set by setTime (the ray's time).
  void setMovers(std::vector<Mover> movers);
  void setTime(double t_s);
  const std::vector<Mover>& movers() const { return movers_; }

  const SceneGeometry& geometry() const { return geo_; }
  size_t primitiveCount() const { return geo_.boxes.size() + geo_.cylinders.size() + geo_.spheres.size(); }

 private:
  std::optional<Hit> castGround(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                                double t_max) const;
  void buildGroundGrid();
  void testCell(int cx, int cy, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                std::optional<Hit>& best, double& t_best);

  SceneGeometry geo_;
  std::vector<Mover> movers_;
  std::vector<Box> mover_now_;  // the movers present at the current time
  double mover_t_s_ = -1e300;
  double cell_m_;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();  // corner of cell (0, 0)
  int nx_ = 0, ny_ = 0;
  std::vector<uint32_t> cell_begin_;     // CSR layout: cell i holds items_[cell_begin_[i] .. cell_begin_[i+1])
  std::vector<uint32_t> items_;          // primitive id: boxes, then cylinders, then spheres
  std::vector<uint32_t> stamp_;          // per primitive: last ray that tested it
  std::vector<Eigen::Vector2d> box_cs_;  // per box: cos and sin of its yaw
  uint32_t ray_id_ = 0;
  // Hilly ground: an upper bound of the height per cell, so a ray skips the cells it passes above.
  double g_cell_m_ = 2.0;
  Eigen::Vector2d g_origin_ = Eigen::Vector2d::Zero();
  int g_nx_ = 0, g_ny_ = 0;
  std::vector<float> g_max_;    // height bound per cell
  std::vector<float> g_slope_;  // |gradient| bound per cell
};

}  // namespace liwo::sim
