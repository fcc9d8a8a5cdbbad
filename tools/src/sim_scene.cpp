#include "liwo/tools/sim_scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace liwo::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The root of f bracketed by f(a) > 0 >= f(b): Illinois-style false position to 0.2 mm (a tenth of the range
// resolution).
template <class F>
double refineRoot(const F& f, double a, double fa, double b, double fb) {
  for (int k = 0; k < 40 && b - a > 2e-4; ++k) {
    const double m = b - fb * (b - a) / (fb - fa);
    const double fm = f(m);
    if (fm > 0.0) {
      a = m;
      fa = fm;
      fb *= 0.5;
    } else {
      b = m;
      fb = fm;
      fa *= 0.5;
    }
  }
  return 0.5 * (a + b);
}

Hit makeHit(double t, Eigen::Vector3d n, const Eigen::Vector3d& d, double refl, bool foliage = false) {
  if (n.dot(d) > 0) n = -n;
  return {t, n, refl, foliage};
}

}  // namespace

double Ground::height(double x, double y) const {
  double z = z0_m + slope.x() * x + slope.y() * y;
  for (const Hill& h : hills) {
    const double dx = x - h.center.x(), dy = y - h.center.y();
    z += h.height_m * std::exp(-(dx * dx + dy * dy) / (2.0 * h.sigma_m * h.sigma_m));
  }
  for (const RoughWave& w : waves)
    z += w.amplitude_m * std::sin(w.k_radpm.x() * x + w.k_radpm.y() * y + w.phase_rad);
  return z;
}

Eigen::Vector2d Ground::gradient(double x, double y) const {
  Eigen::Vector2d g = slope;
  for (const Hill& h : hills) {
    const double dx = x - h.center.x(), dy = y - h.center.y(), s2 = h.sigma_m * h.sigma_m;
    const double e = h.height_m * std::exp(-(dx * dx + dy * dy) / (2.0 * s2));
    g += Eigen::Vector2d(-dx / s2 * e, -dy / s2 * e);
  }
  for (const RoughWave& w : waves)
    g += w.amplitude_m * std::cos(w.k_radpm.x() * x + w.k_radpm.y() * y + w.phase_rad) * w.k_radpm;
  return g;
}

Eigen::Matrix2d Ground::hessian(double x, double y) const {
  Eigen::Matrix2d H = Eigen::Matrix2d::Zero();
  for (const Hill& h : hills) {
    const double dx = x - h.center.x(), dy = y - h.center.y(), s2 = h.sigma_m * h.sigma_m;
    const double e = h.height_m * std::exp(-(dx * dx + dy * dy) / (2.0 * s2));
    H(0, 0) += (dx * dx / s2 - 1.0) / s2 * e;
    H(1, 1) += (dy * dy / s2 - 1.0) / s2 * e;
    H(0, 1) += dx * dy / (s2 * s2) * e;
  }
  for (const RoughWave& w : waves) {
    const double a = -w.amplitude_m * std::sin(w.k_radpm.x() * x + w.k_radpm.y() * y + w.phase_rad);
    H(0, 0) += a * w.k_radpm.x() * w.k_radpm.x();
    H(1, 1) += a * w.k_radpm.y() * w.k_radpm.y();
    H(0, 1) += a * w.k_radpm.x() * w.k_radpm.y();
  }
  H(1, 0) = H(0, 1);
  return H;
}

double Ground::maxSlope() const {
  double g = slope.norm();
  for (const Hill& h : hills) g += std::abs(h.height_m) / h.sigma_m * std::exp(-0.5);  // max of |∇ gaussian|
  for (const RoughWave& w : waves) g += std::abs(w.amplitude_m) * w.k_radpm.norm();
  return g;
}

double Ground::roughAmplitude() const {
  double a = 0.0;
  for (const RoughWave& w : waves) a += std::abs(w.amplitude_m);
  return a;
}

std::optional<Box> Mover::at(double t_s) const {
  const double u = (t_s - t0_s) / dt_s;
  if (poses.empty() || u < 0.0 || u > static_cast<double>(poses.size() - 1)) return std::nullopt;
  const size_t last = poses.size() - 1;
  const size_t i = std::min(static_cast<size_t>(u), last == 0 ? 0 : last - 1);
  const MoverPose& a = poses[i];
  const MoverPose& b = poses[std::min(i + 1, poses.size() - 1)];
  if (!a.present || !b.present) return std::nullopt;
  const double f = std::clamp(u - static_cast<double>(i), 0.0, 1.0);
  const double dyaw = std::remainder(b.yaw_rad - a.yaw_rad, 2.0 * std::numbers::pi);
  Box box;
  box.center = Eigen::Vector3d(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), a.z + f * (b.z - a.z));
  box.half_m = half_m;
  box.yaw_rad = a.yaw_rad + f * dyaw;
  box.reflectivity = reflectivity;
  return box;
}

std::optional<Hit> intersectBox(const Box& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                                double t_max) {
  return intersectBoxCS(b, std::cos(b.yaw_rad), std::sin(b.yaw_rad), o, d, t_min, t_max);
}

std::optional<Hit> intersectBoxCS(const Box& b, double c, double s, const Eigen::Vector3d& o,
                                  const Eigen::Vector3d& d, double t_min, double t_max) {
  const Eigen::Vector3d rel = o - b.center;
  const Eigen::Vector3d lo(c * rel.x() + s * rel.y(), -s * rel.x() + c * rel.y(), rel.z());
  const Eigen::Vector3d ld(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
  double t_near = -kInf, t_far = kInf;
  int axis = 0;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(ld[i]) < 1e-15) {
      if (std::abs(lo[i]) > b.half_m[i]) return std::nullopt;
      continue;
    }
    double t1 = (-b.half_m[i] - lo[i]) / ld[i], t2 = (b.half_m[i] - lo[i]) / ld[i];
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > t_near) {
      t_near = t1;
      axis = i;
    }
    t_far = std::min(t_far, t2);
  }
  if (t_near > t_far || t_near <= t_min || t_near >= t_max) return std::nullopt;
  Eigen::Vector3d n_local = Eigen::Vector3d::Zero();
  n_local[axis] = 1.0;
  const Eigen::Vector3d n(c * n_local.x() - s * n_local.y(), s * n_local.x() + c * n_local.y(), n_local.z());
  return makeHit(t_near, n, d, b.reflectivity);
}

std::optional<Hit> intersectCylinder(const Cylinder& cy, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                     double t_min, double t_max) {
  double t_best = t_max;
  Eigen::Vector3d n_best = Eigen::Vector3d::Zero();
  const double ox = o.x() - cy.center.x(), oy = o.y() - cy.center.y();
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-15) {
    const double bh = ox * d.x() + oy * d.y();  // half of b
    const double cc = ox * ox + oy * oy - cy.radius_m * cy.radius_m;
    const double disc = bh * bh - a * cc;
    if (disc >= 0) {
      const double t = (-bh - std::sqrt(disc)) / a;  // entering the side (from outside)
      const double z = o.z() + t * d.z();
      if (t > t_min && t < t_best && z >= cy.z_min_m && z <= cy.z_max_m) {
        t_best = t;
        n_best = Eigen::Vector3d(ox + t * d.x(), oy + t * d.y(), 0.0) / cy.radius_m;
      }
    }
  }
  if (std::abs(d.z()) > 1e-15) {
    for (const double zc : {cy.z_min_m, cy.z_max_m}) {
      const double t = (zc - o.z()) / d.z();
      const double x = ox + t * d.x(), y = oy + t * d.y();
      if (t > t_min && t < t_best && x * x + y * y <= cy.radius_m * cy.radius_m) {
        t_best = t;
        n_best = Eigen::Vector3d::UnitZ();
      }
    }
  }
  if (t_best >= t_max) return std::nullopt;
  return makeHit(t_best, n_best, d, cy.reflectivity);
}

std::optional<Hit> intersectSphere(const Sphere& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   double t_min, double t_max) {
  const Eigen::Vector3d oc = o - s.center;
  const double bh = oc.dot(d);
  const double disc = bh * bh - (oc.squaredNorm() - s.radius_m * s.radius_m);
  if (disc < 0) return std::nullopt;
  const double t = -bh - std::sqrt(disc);
  if (t <= t_min || t >= t_max) return std::nullopt;
  Hit h = makeHit(t, (oc + t * d) / s.radius_m, d, s.reflectivity, s.foliage);
  h.chord_m = 2.0 * std::sqrt(disc);
  return h;
}

std::optional<Hit> intersectGround(const Ground& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   double t_min, double t_max) {
  // f(t) = height of the ray above the ground; the first root in (t_min, t_max) is the hit.
  auto f = [&](double t) { return o.z() + t * d.z() - g.height(o.x() + t * d.x(), o.y() + t * d.y()); };
  auto normalAt = [&](double t) {
    const Eigen::Vector2d gr = g.gradient(o.x() + t * d.x(), o.y() + t * d.y());
    return Eigen::Vector3d(-gr.x(), -gr.y(), 1.0).normalized();
  };
  if (g.hills.empty() && !g.waves.empty()) {  // a rough plane: march only where the ray is inside the rough band
    const double A = g.roughAmplitude() + 1e-6;
    const double f0 = o.z() - (g.z0_m + g.slope.x() * o.x() + g.slope.y() * o.y());  // above the smooth plane
    const double rate = d.z() - g.slope.x() * d.x() - g.slope.y() * d.y();
    double t_a = std::max(t_min, 0.0), t_b = t_max;
    if (rate < 0.0) {
      t_a = std::max(t_a, (f0 - A) / -rate);
      t_b = std::min(t_b, (f0 + A) / -rate);
    } else if (f0 > A) {
      return std::nullopt;
    }
    if (t_a >= t_b) return std::nullopt;
    // Steeper than any wave: the height above the ground falls monotonically, one root in the band.
    // Bound of the waves' slope along this ray (tighter than the isotropic one: more rays take the fast path).
    double wave_rate = 0.0;
    for (const RoughWave& w : g.waves)
      wave_rate += std::abs(w.amplitude_m * (w.k_radpm.x() * d.x() + w.k_radpm.y() * d.y()));
    const double dxy = std::hypot(d.x(), d.y());
    std::optional<double> t;
    if (rate + wave_rate < 0.0) {
      // Safeguarded Newton from the smooth plane's hit (f is nearly linear: two or three steps).
      double a = t_a, b = t_b, tt = std::clamp(f0 / -rate, t_a, t_b);
      for (int k = 0; k < 20; ++k) {
        const double x = o.x() + tt * d.x(), y = o.y() + tt * d.y();
        double z = g.z0_m + g.slope.x() * x + g.slope.y() * y,
               slope_along = g.slope.x() * d.x() + g.slope.y() * d.y();
        for (const RoughWave& w : g.waves) {
          const double th = w.k_radpm.x() * x + w.k_radpm.y() * y + w.phase_rad;
          z += w.amplitude_m * std::sin(th);
          slope_along += w.amplitude_m * std::cos(th) * (w.k_radpm.x() * d.x() + w.k_radpm.y() * d.y());
        }
        const double fz = o.z() + tt * d.z() - z;
        if (std::abs(fz) < 2e-5) break;  // 0.02 mm below or above the surface
        (fz > 0.0 ? a : b) = tt;
        double next = tt - fz / (d.z() - slope_along);
        if (!(next > a && next < b)) next = 0.5 * (a + b);
        tt = next;
      }
      if (tt < t_max && f(tt) <= 2e-5 && (tt > t_a || f(t_a) <= 2e-5)) t = tt;
    } else {
      const double along = std::abs(g.slope.x() * d.x() + g.slope.y() * d.y()) + wave_rate;
      t = marchGround(g, o, d, t_a, t_b, dxy > 1e-12 ? along / dxy : -1.0);
    }
    if (!t || *t <= t_min || *t >= t_max) return std::nullopt;
    return makeHit(*t, normalAt(*t), d, g.reflectivity);
  }
  if (g.hills.empty()) {  // a plane: closed form
    const double f0 = f(0.0);
    const double rate = d.z() - g.slope.x() * d.x() - g.slope.y() * d.y();
    if (f0 <= 0.0 || rate >= 0.0) return std::nullopt;
    const double t = -f0 / rate;
    if (t <= t_min || t >= t_max) return std::nullopt;
    return makeHit(t, normalAt(t), d, g.reflectivity);
  }
  const auto t = marchGround(g, o, d, std::max(t_min, 0.0), t_max);
  if (!t || *t <= t_min) return std::nullopt;
  return makeHit(*t, normalAt(*t), d, g.reflectivity);
}

std::optional<double> marchGround(const Ground& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_a,
                                  double t_b, double max_slope) {
  // March with steps that cannot cross the surface (|f'| <= L), then refine the bracketed root.
  auto f = [&](double t) { return o.z() + t * d.z() - g.height(o.x() + t * d.x(), o.y() + t * d.y()); };
  const double L = std::abs(d.z()) + (max_slope < 0 ? g.maxSlope() : max_slope) * std::hypot(d.x(), d.y()) + 1e-9;
  double t = t_a;
  double ft = f(t);
  if (ft <= 0.0) return t;  // at or below the ground already
  for (int it = 0; it < 4096 && t < t_b; ++it) {
    const double step = std::max(ft / L, 0.05 + 0.002 * t);
    const double t_next = std::min(t + step, t_b);
    const double f_next = f(t_next);
    if (f_next <= 0.0) return refineRoot(f, t, ft, t_next, f_next);
    t = t_next;
    ft = f_next;
  }
  return std::nullopt;
}

Scene::Scene(SceneGeometry geometry, double cell_m) : geo_(std::move(geometry)), cell_m_(cell_m) {
  // XY bounds of each primitive.
  std::vector<Eigen::Vector4d> bounds;  // min x, min y, max x, max y
  for (const Box& b : geo_.boxes) {
    const double c = std::abs(std::cos(b.yaw_rad)), s = std::abs(std::sin(b.yaw_rad));
    const double ex = c * b.half_m.x() + s * b.half_m.y(), ey = s * b.half_m.x() + c * b.half_m.y();
    bounds.emplace_back(b.center.x() - ex, b.center.y() - ey, b.center.x() + ex, b.center.y() + ey);
  }
  for (const Cylinder& c : geo_.cylinders)
    bounds.emplace_back(c.center.x() - c.radius_m, c.center.y() - c.radius_m, c.center.x() + c.radius_m,
                        c.center.y() + c.radius_m);
  for (const Sphere& s : geo_.spheres)
    bounds.emplace_back(s.center.x() - s.radius_m, s.center.y() - s.radius_m, s.center.x() + s.radius_m,
                        s.center.y() + s.radius_m);
  stamp_.assign(bounds.size(), 0);
  for (const Box& b : geo_.boxes) box_cs_.emplace_back(std::cos(b.yaw_rad), std::sin(b.yaw_rad));
  buildGroundGrid();
  if (bounds.empty()) return;
  Eigen::Vector2d lo(kInf, kInf), hi(-kInf, -kInf);
  for (const auto& b : bounds) {
    lo = lo.cwiseMin(b.head<2>());
    hi = hi.cwiseMax(b.tail<2>());
  }
  origin_ = lo - Eigen::Vector2d::Constant(1e-3);
  // Keep the grid bounded (a very long tunnel gets coarser cells rather than millions of them).
  const double extent = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  cell_m_ = std::max(cell_m_, extent / 4096.0);
  nx_ = static_cast<int>(std::ceil((hi.x() - origin_.x()) / cell_m_)) + 1;
  ny_ = static_cast<int>(std::ceil((hi.y() - origin_.y()) / cell_m_)) + 1;
  if (static_cast<double>(nx_) * ny_ > 4e7) {  // huge sparse extents: coarsen until the grid fits
    const double f = std::sqrt(static_cast<double>(nx_) * ny_ / 4e7);
    cell_m_ *= f;
    nx_ = static_cast<int>(std::ceil((hi.x() - origin_.x()) / cell_m_)) + 1;
    ny_ = static_cast<int>(std::ceil((hi.y() - origin_.y()) / cell_m_)) + 1;
  }
  std::vector<uint32_t> counts(static_cast<size_t>(nx_) * ny_ + 1, 0);
  auto forCells = [&](const Eigen::Vector4d& b, auto&& fn) {
    const int x0 = static_cast<int>((b[0] - origin_.x()) / cell_m_),
              x1 = static_cast<int>((b[2] - origin_.x()) / cell_m_);
    const int y0 = static_cast<int>((b[1] - origin_.y()) / cell_m_),
              y1 = static_cast<int>((b[3] - origin_.y()) / cell_m_);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) fn(static_cast<size_t>(y) * nx_ + x);
  };
  for (const auto& b : bounds) forCells(b, [&](size_t c) { ++counts[c + 1]; });
  for (size_t i = 1; i < counts.size(); ++i) counts[i] += counts[i - 1];
  cell_begin_ = counts;
  items_.resize(counts.back());
  for (uint32_t id = 0; id < bounds.size(); ++id)
    forCells(bounds[id], [&](size_t c) { items_[counts[c]++] = id; });
}

void Scene::buildGroundGrid() {
  const Ground& g = geo_.ground;
  if (g.hills.empty()) return;
  // Cover the objects and the hills, with a LiDAR range of margin.
  Eigen::Vector2d lo(kInf, kInf), hi(-kInf, -kInf);
  for (const Hill& h : g.hills) {
    lo = lo.cwiseMin(h.center - Eigen::Vector2d::Constant(3.0 * h.sigma_m));
    hi = hi.cwiseMax(h.center + Eigen::Vector2d::Constant(3.0 * h.sigma_m));
  }
  for (const Box& b : geo_.boxes) {
    lo = lo.cwiseMin(b.center.head<2>());
    hi = hi.cwiseMax(b.center.head<2>());
  }
  constexpr double kMargin = 150.0;
  lo -= Eigen::Vector2d::Constant(kMargin);
  hi += Eigen::Vector2d::Constant(kMargin);
  g_cell_m_ = std::max(2.0, std::sqrt((hi - lo).prod() / 4e6));  // at most ~4 M cells
  g_origin_ = lo;
  g_nx_ = static_cast<int>(std::ceil((hi.x() - lo.x()) / g_cell_m_));
  g_ny_ = static_cast<int>(std::ceil((hi.y() - lo.y()) / g_cell_m_));
  g_max_.resize(static_cast<size_t>(g_nx_) * g_ny_);
  g_slope_.resize(g_max_.size());
  // Over a 3x3 lattice per cell: max height and slope, plus what the slope (resp. curvature) bound allows at
  // the farthest distance (0.36 cell) of any point of the cell from the lattice.
  // Bounds of the smooth part only; the waves add their amplitude to the height bound here and their slope
  // along each ray in castGround (a tight bound: their curvature would loosen the cell bounds a lot).
  Ground smooth = g;
  smooth.waves.clear();
  const double rough = g.roughAmplitude();
  double curvature = 0.0;
  for (const Hill& h : g.hills) curvature += std::abs(h.height_m) / (h.sigma_m * h.sigma_m);
  const double reach = 0.36 * g_cell_m_;
  for (int y = 0; y < g_ny_; ++y)
    for (int x = 0; x < g_nx_; ++x) {
      double m = -kInf, sl = 0.0;
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) {
          const double px = g_origin_.x() + (x + 0.5 * i) * g_cell_m_,
                       py = g_origin_.y() + (y + 0.5 * j) * g_cell_m_;
          m = std::max(m, smooth.height(px, py));
          sl = std::max(sl, smooth.gradient(px, py).norm());
        }
      const double slope = std::min(smooth.maxSlope(), sl + curvature * reach);
      g_slope_[static_cast<size_t>(y) * g_nx_ + x] = static_cast<float>(slope * 1.01 + 1e-4);
      g_max_[static_cast<size_t>(y) * g_nx_ + x] = static_cast<float>(m + slope * reach + 0.01 + rough);
    }
}

std::optional<Hit> Scene::castGround(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                                     double t_max) const {
  const Ground& g = geo_.ground;
  if (g_max_.empty()) return intersectGround(g, o, d, t_min, t_max);
  const Eigen::Vector2d o2(o.x() - g_origin_.x(), o.y() - g_origin_.y());
  const int cx0 = static_cast<int>(std::floor(o2.x() / g_cell_m_)),
            cy0 = static_cast<int>(std::floor(o2.y() / g_cell_m_));
  if (cx0 < 0 || cy0 < 0 || cx0 >= g_nx_ || cy0 >= g_ny_) return intersectGround(g, o, d, t_min, t_max);
  auto hitAt = [&](double t) -> std::optional<Hit> {
    if (t <= t_min || t >= t_max) return std::nullopt;
    const Eigen::Vector2d gr = g.gradient(o.x() + t * d.x(), o.y() + t * d.y());
    return makeHit(t, Eigen::Vector3d(-gr.x(), -gr.y(), 1.0).normalized(), d, g.reflectivity);
  };
  // The waves' slope along this ray, per unit of horizontal distance (added to the cells' smooth bound).
  const double dxy = std::hypot(d.x(), d.y());
  double wave_slope = 0.0;
  for (const RoughWave& w : g.waves)
    wave_slope += std::abs(w.amplitude_m * (w.k_radpm.x() * d.x() + w.k_radpm.y() * d.y()));
  wave_slope = dxy > 1e-12 ? wave_slope / dxy * 1.01 : g.maxSlope();
  int cx = cx0, cy = cy0;
  const int sx = d.x() > 0 ? 1 : -1, sy = d.y() > 0 ? 1 : -1;
  const double dtx = std::abs(d.x()) < 1e-15 ? kInf : g_cell_m_ / std::abs(d.x());
  const double dty = std::abs(d.y()) < 1e-15 ? kInf : g_cell_m_ / std::abs(d.y());
  double tx = std::abs(d.x()) < 1e-15 ? kInf : ((cx + (sx > 0 ? 1 : 0)) * g_cell_m_ - o2.x()) / d.x();
  double ty = std::abs(d.y()) < 1e-15 ? kInf : ((cy + (sy > 0 ? 1 : 0)) * g_cell_m_ - o2.y()) / d.y();
  double t_in = std::max(t_min, 0.0);
  while (t_in < t_max) {
    const double t_out = std::min({tx, ty, t_max});
    const double z_low = o.z() + std::min(t_in * d.z(), t_out * d.z());
    const size_t cell = static_cast<size_t>(cy) * g_nx_ + cx;
    if (z_low <= g_max_[cell]) {  // the ray may touch the ground in this cell
      if (const auto t = marchGround(g, o, d, t_in, t_out, g_slope_[cell] + wave_slope)) return hitAt(*t);
    }
    t_in = t_out;
    if (t_out >= t_max) break;
    if (tx < ty) {
      cx += sx;
      tx += dtx;
    } else {
      cy += sy;
      ty += dty;
    }
    if (cx < 0 || cy < 0 || cx >= g_nx_ || cy >= g_ny_) {  // left the grid: plain march for the rest
      const auto t = marchGround(g, o, d, t_in, t_max);
      return t ? hitAt(*t) : std::nullopt;
    }
  }
  return std::nullopt;
}

void Scene::testCell(int cx, int cy, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                     std::optional<Hit>& best, double& t_best) {
  const size_t cell = static_cast<size_t>(cy) * nx_ + cx;
  const uint32_t nb = static_cast<uint32_t>(geo_.boxes.size()), nc = static_cast<uint32_t>(geo_.cylinders.size());
  for (uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
    const uint32_t id = items_[k];
    if (stamp_[id] == ray_id_) continue;  // already tested in an earlier cell
    stamp_[id] = ray_id_;
    std::optional<Hit> h;
    if (id < nb)
      h = intersectBoxCS(geo_.boxes[id], box_cs_[id].x(), box_cs_[id].y(), o, d, t_min, t_best);
    else if (id < nb + nc)
      h = intersectCylinder(geo_.cylinders[id - nb], o, d, t_min, t_best);
    else
      h = intersectSphere(geo_.spheres[id - nb - nc], o, d, t_min, t_best);
    if (h && h->range_m < t_best) {
      t_best = h->range_m;
      best = h;
    }
  }
}

void Scene::setMovers(std::vector<Mover> movers) {
  movers_ = std::move(movers);
  mover_t_s_ = -1e300;
  setTime(0.0);
}

void Scene::setTime(double t_s) {
  // Within 20 us (the lasers of one firing sequence) a mover moves < 0.3 mm: keep its pose.
  if (movers_.empty() || std::abs(t_s - mover_t_s_) < 20e-6) return;
  mover_t_s_ = t_s;
  mover_now_.clear();
  for (const Mover& m : movers_)
    if (auto b = m.at(t_s)) mover_now_.push_back(*b);
}

std::optional<Hit> Scene::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min, double t_max) {
  std::optional<Hit> best = castGround(o, d, t_min, t_max);
  double t_best = best ? best->range_m : t_max;
  for (const Box& b : mover_now_) {  // few: a bounding-sphere test, then the slabs
    const Eigen::Vector3d oc = b.center - o;
    const double along = oc.dot(d), r2 = b.half_m.squaredNorm();
    if (along < -std::sqrt(r2) || (oc - along * d).squaredNorm() > r2) continue;
    if (auto h = intersectBox(b, o, d, t_min, t_best)) {
      t_best = h->range_m;
      best = h;
    }
  }
  if (items_.empty()) return best;
  if (++ray_id_ == 0) {  // stamp wrap-around: clear once every 2^32 rays
    std::fill(stamp_.begin(), stamp_.end(), 0);
    ray_id_ = 1;
  }
  // Clip the ray's XY projection to the grid, then walk its cells in order (Amanatides & Woo).
  const Eigen::Vector2d o2(o.x() - origin_.x(), o.y() - origin_.y());
  const Eigen::Vector2d size(nx_ * cell_m_, ny_ * cell_m_);
  double t0 = std::max(t_min, 0.0), t1 = t_best;
  for (int i = 0; i < 2; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (o2[i] < 0 || o2[i] >= size[i]) return best;
      continue;
    }
    double a = (0.0 - o2[i]) / d[i], b = (size[i] - o2[i]) / d[i];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  if (t0 > t1) return best;
  const Eigen::Vector2d p = o2 + t0 * d.head<2>();
  int cx = std::clamp(static_cast<int>(p.x() / cell_m_), 0, nx_ - 1);
  int cy = std::clamp(static_cast<int>(p.y() / cell_m_), 0, ny_ - 1);
  const int sx = d.x() > 0 ? 1 : -1, sy = d.y() > 0 ? 1 : -1;
  const double dtx = std::abs(d.x()) < 1e-15 ? kInf : cell_m_ / std::abs(d.x());
  const double dty = std::abs(d.y()) < 1e-15 ? kInf : cell_m_ / std::abs(d.y());
  double tx = std::abs(d.x()) < 1e-15 ? kInf : ((cx + (sx > 0 ? 1 : 0)) * cell_m_ - o2.x()) / d.x();
  double ty = std::abs(d.y()) < 1e-15 ? kInf : ((cy + (sy > 0 ? 1 : 0)) * cell_m_ - o2.y()) / d.y();
  while (true) {
    testCell(cx, cy, o, d, t_min, best, t_best);
    const double t_exit = std::min(tx, ty);
    if (t_best <= t_exit || t_exit >= t1) break;  // the hit lies in a cell already walked
    if (tx < ty) {
      cx += sx;
      tx += dtx;
      if (cx < 0 || cx >= nx_) break;
    } else {
      cy += sy;
      ty += dty;
      if (cy < 0 || cy >= ny_) break;
    }
  }
  return best;
}

}  // namespace liwo::sim
