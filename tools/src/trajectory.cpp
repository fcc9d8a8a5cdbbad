#include "liwo/tools/trajectory.hpp"

#include <fmt/format.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "liwo/tools/line_parser.hpp"

namespace liwo::eval {

Trajectory parseTum(std::string_view text, const std::string& name) {
  Trajectory traj;
  std::size_t prev_line = 0;
  text::forEachDataLine(text, [&](const text::Line& line) {
    if (line.fields.size() != 8)
      throw text::ParseError(name, line.number,
                             fmt::format("expected 8 fields 't x y z qx qy qz qw', got {}", line.fields.size()));
    double v[8];
    text::parseDoubles(name, line, 0, 8, v);
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    // Scaled by its largest component first: the squared norm of components near 1e154 or more overflows
    // (found by tum_fuzz), while the rotation they describe is well defined.
    const double largest = q.coeffs().cwiseAbs().maxCoeff();
    if (!(largest > 0.0) || !std::isfinite(largest))
      throw text::ParseError(name, line.number, "quaternion has zero norm");
    q.coeffs() /= largest;
    const double norm = q.norm();
    if (!(norm > 1e-9))  // a zero quaternion has no rotation to normalise to
      throw text::ParseError(name, line.number, "quaternion has zero norm");
    q.coeffs() /= norm;
    if (!traj.empty() && !(v[0] > traj.back().t_s))
      throw text::ParseError(name, line.number,
                             fmt::format("time {:.9f} does not increase (previous {:.9f} at line {})", v[0],
                                         traj.back().t_s, prev_line));
    traj.push_back({v[0], Eigen::Vector3d(v[1], v[2], v[3]), q});
    prev_line = line.number;
  });
  return traj;
}

Trajectory readTum(const std::filesystem::path& path) {
  const std::string text = text::readFile(path);
  Trajectory traj = parseTum(text, path.string());
  if (traj.empty()) throw text::ParseError(path.string(), 0, "no pose in file");
  return traj;
}

void writeTum(const std::filesystem::path& path, const Trajectory& traj) {
  std::FILE* f = std::fopen(path.string().c_str(), "w");
  if (f == nullptr) throw std::runtime_error(path.string() + ": cannot open for writing");
  bool ok = std::fputs("# t_s x y z qx qy qz qw\n", f) >= 0;
  for (const auto& s : traj) {
    const auto line = fmt::format("{:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f}\n", s.t_s, s.p.x(),
                                  s.p.y(), s.p.z(), s.q.x(), s.q.y(), s.q.z(), s.q.w());
    ok = ok && std::fputs(line.c_str(), f) >= 0;
  }
  ok = (std::fclose(f) == 0) && ok;
  if (!ok) throw std::runtime_error(path.string() + ": write failed");
}

Association associate(const Trajectory& gt, const Trajectory& est, double max_gap_s) {
  constexpr double kTolS = 1e-6;  // stamps printed with 6 decimals still match the GT end samples
  Association a;
  if (gt.empty()) {
    a.unmatched = est.size();
    return a;
  }
  std::size_t j = 0;  // gt[j].t_s <= t < gt[j+1].t_s, advanced monotonically
  for (std::size_t i = 0; i < est.size(); ++i) {
    const double t = est[i].t_s;
    if (t < gt.front().t_s - kTolS || t > gt.back().t_s + kTolS) {
      ++a.unmatched;
      continue;
    }
    StampedPose g;
    g.t_s = t;
    if (gt.size() == 1 || t <= gt.front().t_s) {
      g.p = gt.front().p;
      g.q = gt.front().q;
    } else if (t >= gt.back().t_s) {
      g.p = gt.back().p;
      g.q = gt.back().q;
    } else {
      while (j + 1 < gt.size() && gt[j + 1].t_s <= t) ++j;
      if (j + 1 >= gt.size()) j = gt.size() - 2;
      const StampedPose& a0 = gt[j];
      const StampedPose& a1 = gt[j + 1];
      const bool exact = std::abs(t - a0.t_s) <= kTolS || std::abs(t - a1.t_s) <= kTolS;
      if (!exact && a1.t_s - a0.t_s > max_gap_s) {
        ++a.unmatched;
        continue;
      }
      const double alpha = std::clamp((t - a0.t_s) / (a1.t_s - a0.t_s), 0.0, 1.0);
      g.p = (1.0 - alpha) * a0.p + alpha * a1.p;
      g.q = a0.q.slerp(alpha, a1.q).normalized();
    }
    a.gt.push_back(g);
    a.est.push_back(est[i]);
    a.est_index.push_back(i);
  }
  return a;
}

AlignMode parseAlignMode(std::string_view s) {
  if (s == "none") return AlignMode::kNone;
  if (s == "se3") return AlignMode::kSE3;
  if (s == "sim3") return AlignMode::kSim3;
  throw std::invalid_argument("alignment must be se3, sim3 or none, got '" + std::string(s) + "'");
}

const char* toString(AlignMode m) {
  switch (m) {
    case AlignMode::kNone:
      return "none";
    case AlignMode::kSE3:
      return "se3";
    case AlignMode::kSim3:
      return "sim3";
  }
  return "?";
}

Alignment umeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                  bool with_scale) {
  if (src.size() != dst.size()) throw std::invalid_argument("umeyama: point sets differ in size");
  Alignment out;
  const std::size_t n = src.size();
  if (n == 0) return out;
  Eigen::Vector3d mu_src = Eigen::Vector3d::Zero(), mu_dst = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mu_src += src[i];
    mu_dst += dst[i];
  }
  mu_src /= static_cast<double>(n);
  mu_dst /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // (1/n) sum (dst - mu_dst)(src - mu_src)^T
  double var_src = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = src[i] - mu_src;
    cov += (dst[i] - mu_dst) * a.transpose();
    var_src += a.squaredNorm();
  }
  cov /= static_cast<double>(n);
  var_src /= static_cast<double>(n);
  // All source points equal (within rounding of their spread): rotation and scale are unobservable.
  const double scale_ref = std::max(1.0, mu_src.squaredNorm());
  if (var_src <= 1e-20 * scale_ref) {
    out.t = mu_dst - mu_src;
    return out;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  Eigen::Vector3d s_diag(1.0, 1.0, 1.0);
  if (U.determinant() * V.determinant() < 0.0) s_diag.z() = -1.0;  // the reflection fix of Umeyama eq. (39)
  out.R = U * s_diag.asDiagonal() * V.transpose();
  if (with_scale) {
    const double trace_ds = svd.singularValues().dot(s_diag);
    out.scale = trace_ds / var_src;
    if (!(out.scale > 0.0)) out.scale = 1.0;  // dst collapsed to a point or anti-correlated: no usable scale
  }
  out.t = mu_dst - out.scale * out.R * mu_src;
  return out;
}

Alignment align(const Trajectory& gt, const Trajectory& est, AlignMode mode) {
  if (gt.size() != est.size()) throw std::invalid_argument("align: trajectories are not paired");
  if (mode == AlignMode::kNone) return {};
  std::vector<Eigen::Vector3d> src, dst;
  src.reserve(est.size());
  dst.reserve(gt.size());
  for (std::size_t i = 0; i < est.size(); ++i) {
    src.push_back(est[i].p);
    dst.push_back(gt[i].p);
  }
  return umeyama(src, dst, mode == AlignMode::kSim3);
}

Trajectory transformed(const Trajectory& traj, const Alignment& a) {
  Trajectory out = traj;
  const Eigen::Quaterniond qR(a.R);
  for (auto& s : out) {
    s.p = a.scale * (a.R * s.p) + a.t;
    s.q = (qR * s.q).normalized();
  }
  return out;
}

double pathLength(const Trajectory& traj) {
  double len = 0.0;
  for (std::size_t i = 1; i < traj.size(); ++i) len += (traj[i].p - traj[i - 1].p).norm();
  return len;
}

}  // namespace liwo::eval
