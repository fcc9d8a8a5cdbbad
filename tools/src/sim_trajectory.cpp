#include "liwo/tools/sim_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "liwo/core/so3.hpp"

namespace liwo::sim {
namespace {

// Quintic smoothstep S(u) = 6u^5 - 15u^4 + 10u^3, its derivative and its integral from 0.
double smooth(double u) {
  return u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
}
double smoothDot(double u) {
  return 30.0 * u * u * (1.0 - u) * (1.0 - u);
}
double smoothInt(double u) {
  return u * u * u * u * (2.5 + u * (-3.0 + u));
}
constexpr double kSmoothPeak = 1.875;  // max of smoothDot

// 5-point Gauss-Legendre nodes and weights on [-1, 1].
constexpr double kGlX[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
constexpr double kGlW[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665,
                            0.2369268850561891};

void compose(double x, double y, double psi, double x2, double y2, double psi2, double& xo, double& yo,
             double& psio) {
  const double c = std::cos(psi), s = std::sin(psi);
  xo = x + c * x2 - s * y2;
  yo = y + s * x2 + c * y2;
  psio = psi + psi2;
}

}  // namespace

Trajectory::Trajectory(const TrajectorySpec& spec, const Ground& ground, double duration_s)
    : spec_(spec), ground_(ground), duration_s_(duration_s) {
  if (spec_.phases.empty()) throw std::invalid_argument("trajectory: no speed phases");
  if (!(spec_.max_acc_mps2 > 0)) throw std::invalid_argument("trajectory: max_acc_mps2 must be > 0");
  const double tau = spec_.turn_ramp_fraction;
  if (!(tau > 0 && tau <= 0.5)) throw std::invalid_argument("trajectory: turn_ramp_fraction must be in (0, 0.5]");
  // Speed phases, cycled from repeat_from until the duration is covered.
  double t = 0.0, s = 0.0, v = 0.0;
  size_t i = 0;
  while (t <= duration_s + 1.0) {
    if (i >= spec_.phases.size()) {
      if (spec_.repeat_from < 0 || spec_.repeat_from >= static_cast<int>(spec_.phases.size())) break;
      i = static_cast<size_t>(spec_.repeat_from);
    }
    const SpeedPhase& ph = spec_.phases[i++];
    if (ph.speed_mps < 0 || ph.hold_s < 0) throw std::invalid_argument("trajectory: negative speed or hold");
    Phase p{};
    p.t0 = t;
    p.v0 = v;
    p.v1 = ph.speed_mps;
    p.ramp_s = kSmoothPeak * std::abs(p.v1 - p.v0) / spec_.max_acc_mps2;
    p.s0 = s;
    p.t_end = t + p.ramp_s + ph.hold_s;
    if (p.t_end <= t) continue;  // an empty phase
    phases_.push_back(p);
    s += 0.5 * (p.v0 + p.v1) * p.ramp_s + p.v1 * ph.hold_s;
    v = p.v1;
    t = p.t_end;
  }
  // Path segments and quadrature knots (every <= 2 m, and at every segment boundary).
  double s0 = 0.0, psi = 0.0;
  for (const PathSegment& ps : spec_.path) {
    if (!(ps.length_m > 0)) throw std::invalid_argument("trajectory: path segment length must be > 0");
    segs_.push_back({s0, ps.length_m, ps.turn_rad, psi, ps.turn_rad / (ps.length_m * (1.0 - tau))});
    s0 += ps.length_m;
    psi += ps.turn_rad;
  }
  path_length_ = s0;
  double x = 0.0, y = 0.0;
  for (int k = 0; k < static_cast<int>(segs_.size()); ++k) {
    const Seg& sg = segs_[k];
    const int n = std::max(1, static_cast<int>(std::ceil(sg.length / 2.0)));
    for (int j = 0; j < n; ++j) {
      const double a = sg.length * j / n, b = sg.length * (j + 1) / n;
      knots_.push_back({sg.s0 + a, x, y, k});
      const double h = 0.5 * (b - a), m = 0.5 * (a + b);
      for (int q = 0; q < 5; ++q) {
        double kappa = 0.0;
        const double ps = headingAt(k, m + h * kGlX[q], kappa);
        x += h * kGlW[q] * std::cos(ps);
        y += h * kGlW[q] * std::sin(ps);
      }
    }
  }
  end_x_ = x;
  end_y_ = y;
  end_psi_ = psi;
}

void Trajectory::speedAt(double t, double& s, double& v, double& a) const {
  if (t <= 0.0) {  // before the start: standing at the start
    s = 0.0;
    v = phases_.front().v0;
    a = 0.0;
    return;
  }
  auto it =
      std::upper_bound(phases_.begin(), phases_.end(), t, [](double tt, const Phase& p) { return tt < p.t_end; });
  if (it == phases_.end()) {  // after the last phase: keep its final speed
    const Phase& p = phases_.back();
    s = p.s0 + 0.5 * (p.v0 + p.v1) * p.ramp_s + p.v1 * (t - p.t0 - p.ramp_s);
    v = p.v1;
    a = 0.0;
    return;
  }
  const Phase& p = *it;
  const double dt = t - p.t0;
  if (dt < p.ramp_s) {
    const double u = dt / p.ramp_s, dv = p.v1 - p.v0;
    v = p.v0 + dv * smooth(u);
    a = dv * smoothDot(u) / p.ramp_s;
    s = p.s0 + p.v0 * dt + dv * p.ramp_s * smoothInt(u);
  } else {
    v = p.v1;
    a = 0.0;
    s = p.s0 + 0.5 * (p.v0 + p.v1) * p.ramp_s + p.v1 * (dt - p.ramp_s);
  }
}

double Trajectory::headingAt(int seg, double s_local, double& kappa) const {
  const Seg& sg = segs_[seg];
  if (sg.turn == 0.0) {
    kappa = 0.0;
    return sg.psi0;
  }
  const double tau = spec_.turn_ramp_fraction;
  const double u = std::clamp(s_local / sg.length, 0.0, 1.0);
  double shape = 1.0, integral = 0.0;  // curvature shape and its integral over u in [0, u]
  if (u < tau) {
    shape = smooth(u / tau);
    integral = tau * smoothInt(u / tau);
  } else if (u <= 1.0 - tau) {
    integral = 0.5 * tau + (u - tau);
  } else {
    shape = smooth((1.0 - u) / tau);
    integral = (1.0 - tau) - tau * smoothInt((1.0 - u) / tau);
  }
  kappa = sg.kappa_max * shape;
  return sg.psi0 + sg.kappa_max * sg.length * integral;
}

void Trajectory::pathLocal(double s, double& x, double& y, double& psi, double& kappa) const {
  auto it = std::upper_bound(knots_.begin(), knots_.end(), s, [](double ss, const Knot& k) { return ss < k.s; });
  const Knot& k = *(it == knots_.begin() ? it : std::prev(it));
  const double s_seg0 = segs_[k.seg].s0;
  x = k.x;
  y = k.y;
  const double h = 0.5 * (s - k.s), m = 0.5 * (s + k.s);
  for (int q = 0; q < 5; ++q) {
    double kq = 0.0;
    const double ps = headingAt(k.seg, m + h * kGlX[q] - s_seg0, kq);
    x += h * kGlW[q] * std::cos(ps);
    y += h * kGlW[q] * std::sin(ps);
  }
  psi = headingAt(k.seg, s - s_seg0, kappa);
}

void Trajectory::pathAt(double s, double& x, double& y, double& psi, double& kappa) const {
  double lx = 0, ly = 0, lpsi = 0;
  double bx = 0, by = 0, bpsi = 0;  // base transform of the current lap
  kappa = 0.0;
  if (path_length_ <= 0.0) {
    lx = s;  // no path: straight ahead
  } else if (s > path_length_ && spec_.loop) {
    const double laps = std::floor(s / path_length_);
    for (int k = 0; k < static_cast<int>(laps); ++k) compose(bx, by, bpsi, end_x_, end_y_, end_psi_, bx, by, bpsi);
    pathLocal(s - laps * path_length_, lx, ly, lpsi, kappa);
  } else if (s > path_length_) {
    const double c = std::cos(end_psi_), sn = std::sin(end_psi_), e = s - path_length_;
    lx = end_x_ + c * e;
    ly = end_y_ + sn * e;
    lpsi = end_psi_;
  } else {
    pathLocal(std::max(s, 0.0), lx, ly, lpsi, kappa);
  }
  double wx, wy, wpsi;
  compose(bx, by, bpsi, lx, ly, lpsi, wx, wy, wpsi);
  compose(spec_.start_xy.x(), spec_.start_xy.y(), spec_.start_yaw_rad, wx, wy, wpsi, x, y, psi);
}

Eigen::Matrix3d Trajectory::orientation(double x, double y, double psi) const {
  // Body x along the heading on the ground, z along the ground normal (the vehicle follows the terrain).
  const Eigen::Vector2d g = ground_.gradient(x, y);
  const double c = std::cos(psi), s = std::sin(psi);
  const Eigen::Vector3d n = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
  const Eigen::Vector3d f0(c, s, g.x() * c + g.y() * s);
  const Eigen::Vector3d left = n.cross(f0).normalized();
  Eigen::Matrix3d R;
  R.col(0) = left.cross(n);
  R.col(1) = left;
  R.col(2) = n;
  return R;
}

void Trajectory::pose(double t_s, Eigen::Vector3d& p, Eigen::Matrix3d& R) const {
  double s, v, a, x, y, psi, kappa;
  speedAt(t_s, s, v, a);
  pathAt(s, x, y, psi, kappa);
  p = Eigen::Vector3d(x, y, ground_.height(x, y) + spec_.imu_height_m);
  R = orientation(x, y, psi);
}

TrajectorySample Trajectory::sample(double t_s) const {
  TrajectorySample out;
  out.t_s = t_s;
  double s, sd, sdd, x, y, psi, kappa;
  speedAt(t_s, s, sd, sdd);
  pathAt(s, x, y, psi, kappa);
  const double c = std::cos(psi), sn = std::sin(psi);
  const Eigen::Vector2d vxy = sd * Eigen::Vector2d(c, sn);
  const Eigen::Vector2d axy = sdd * Eigen::Vector2d(c, sn) + sd * sd * kappa * Eigen::Vector2d(-sn, c);
  const Eigen::Vector2d g = ground_.gradient(x, y);
  const Eigen::Matrix2d H = ground_.hessian(x, y);
  out.p = Eigen::Vector3d(x, y, ground_.height(x, y) + spec_.imu_height_m);
  out.v = Eigen::Vector3d(vxy.x(), vxy.y(), g.dot(vxy));
  out.a = Eigen::Vector3d(axy.x(), axy.y(), vxy.dot(H * vxy) + g.dot(axy));
  out.R = orientation(x, y, psi);
  out.path_s_m = s;
  out.speed_mps = sd;
  // Body rate by central difference of the rotation (error ~ h^2, far below any IMU's resolution).
  constexpr double h = 1e-4;
  Eigen::Vector3d p0, p1;
  Eigen::Matrix3d R0, R1;
  pose(t_s - h, p0, R0);
  pose(t_s + h, p1, R1);
  out.omega_body = so3::log(R0.transpose() * R1) / (2.0 * h);
  return out;
}

double Trajectory::maxHorizontalAcc() const {
  double m = 0.0;
  for (double t = 0.0; t <= duration_s_; t += 0.05) m = std::max(m, sample(t).a.head<2>().norm());
  return m;
}

}  // namespace liwo::sim
