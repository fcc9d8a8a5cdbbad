#include "liwo/tools/metrics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <stdexcept>

namespace liwo::eval {

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Eigen::Isometry3d toIso(const StampedPose& s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = s.q.normalized().toRotationMatrix();
  T.translation() = s.p;
  return T;
}

double angleDeg(const Eigen::Matrix3d& R) {
  // From the quaternion with atan2, not acos of the trace, which loses all precision for small angles.
  const Eigen::Quaterniond q(R);
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w())) * kRadToDeg;
}

// Error of the relative motion i->j of est against that of gt.
Eigen::Isometry3d relativeError(const Trajectory& gt, const Trajectory& est, std::size_t i, std::size_t j) {
  const Eigen::Isometry3d d_gt = toIso(gt[i]).inverse() * toIso(gt[j]);
  const Eigen::Isometry3d d_est = toIso(est[i]).inverse() * toIso(est[j]);
  return d_gt.inverse() * d_est;
}

void requirePaired(const Trajectory& gt, const Trajectory& est) {
  if (gt.size() != est.size()) throw std::invalid_argument("metrics: trajectories are not paired");
}

double niceFloor(double x) {
  const double p = std::pow(10.0, std::floor(std::log10(x)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * p <= x) return m * p;
  return p;
}

}  // namespace

ErrorStats errorStats(std::vector<double> v) {
  ErrorStats s;
  s.count = v.size();
  if (v.empty()) {
    s.rmse = s.mean = s.median = s.std = s.min = s.max = kNaN;
    return s;
  }
  const double n = static_cast<double>(v.size());
  double sum = 0.0, sum2 = 0.0;
  for (double x : v) {
    sum += x;
    sum2 += x * x;
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(sum2 / n);
  double var = 0.0;
  for (double x : v) var += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(var / n);
  std::sort(v.begin(), v.end());
  s.min = v.front();
  s.max = v.back();
  const std::size_t m = v.size() / 2;
  s.median = v.size() % 2 == 1 ? v[m] : 0.5 * (v[m - 1] + v[m]);
  return s;
}

AteResult computeAte(const Trajectory& gt, const Trajectory& est, AlignMode mode) {
  requirePaired(gt, est);
  AteResult r;
  r.mode = mode;
  r.alignment = align(gt, est, mode);
  const Trajectory aligned = transformed(est, r.alignment);
  std::vector<double> rot;
  r.trans_errors_m.reserve(gt.size());
  rot.reserve(gt.size());
  for (std::size_t i = 0; i < gt.size(); ++i) {
    r.trans_errors_m.push_back((aligned[i].p - gt[i].p).norm());
    rot.push_back(angleDeg((gt[i].q.conjugate() * aligned[i].q).toRotationMatrix()));
  }
  r.trans_m = errorStats(r.trans_errors_m);
  r.rot_deg = errorStats(std::move(rot));
  return r;
}

std::vector<double> kittiSegmentLengths() {
  return {100, 200, 300, 400, 500, 600, 700, 800};
}

std::vector<double> autoSegmentLengths(double total_m) {
  if (!(total_m >= 0.02)) return {};
  const double half = 0.5 * total_m;
  std::vector<double> out;
  for (double L : kittiSegmentLengths())
    if (L <= half) out.push_back(L);
  if (out.size() >= 2) return out;
  out.clear();
  const double step = niceFloor(half / 8.0);
  for (int k = 1; k <= 8; ++k) out.push_back(k * step);
  return out;
}

DriftResult computeDrift(const Trajectory& gt, const Trajectory& est, const std::vector<double>& lengths_m,
                         std::size_t step) {
  requirePaired(gt, est);
  if (step == 0) step = 1;
  DriftResult r;
  std::vector<double> dist(gt.size(), 0.0);  // cumulative GT path length
  for (std::size_t k = 1; k < gt.size(); ++k) dist[k] = dist[k - 1] + (gt[k].p - gt[k - 1].p).norm();
  double sum_t = 0.0, sum_r = 0.0;
  for (double L : lengths_m) {
    if (!(L > 0.0)) continue;
    SegmentDrift seg;
    seg.length_m = L;
    for (std::size_t i = 0; i < gt.size(); i += step) {
      const auto it = std::lower_bound(dist.begin() + static_cast<std::ptrdiff_t>(i), dist.end(), dist[i] + L);
      if (it == dist.end()) break;  // later starts cannot fit either
      const std::size_t j = static_cast<std::size_t>(it - dist.begin());
      const Eigen::Isometry3d E = relativeError(gt, est, i, j);
      const double t_err = E.translation().norm() / L;
      const double r_err = angleDeg(E.linear()) / L;
      seg.trans_pct += t_err;
      seg.rot_deg_per_100m += r_err;
      ++seg.count;
    }
    if (seg.count == 0) continue;
    sum_t += seg.trans_pct;
    sum_r += seg.rot_deg_per_100m;
    r.count += seg.count;
    seg.trans_pct *= 100.0 / static_cast<double>(seg.count);
    seg.rot_deg_per_100m *= 100.0 / static_cast<double>(seg.count);
    r.per_length.push_back(seg);
  }
  r.trans_pct = r.count == 0 ? kNaN : 100.0 * sum_t / static_cast<double>(r.count);
  r.rot_deg_per_100m = r.count == 0 ? kNaN : 100.0 * sum_r / static_cast<double>(r.count);
  return r;
}

RpeResult computeRpe(const Trajectory& gt, const Trajectory& est, double delta_s) {
  requirePaired(gt, est);
  RpeResult r;
  r.delta_s = delta_s;
  std::vector<double> te, re;
  if (delta_s > 0.0) {
    std::size_t j = 0;
    for (std::size_t i = 0; i < gt.size(); ++i) {
      const double target = gt[i].t_s + delta_s;
      if (j < i) j = i;
      while (j < gt.size() && gt[j].t_s < target - 1e-9) ++j;
      if (j >= gt.size()) break;
      if (gt[j].t_s - target > 0.5 * delta_s) continue;  // a gap: no pose near the target time
      const Eigen::Isometry3d E = relativeError(gt, est, i, j);
      te.push_back(E.translation().norm());
      re.push_back(angleDeg(E.linear()));
    }
  }
  r.trans_m = errorStats(std::move(te));
  r.rot_deg = errorStats(std::move(re));
  return r;
}

EvalReport evaluate(const Trajectory& gt, const Trajectory& est, const EvalOptions& options) {
  EvalReport r;
  r.options = options;
  r.gt_poses = gt.size();
  r.est_poses = est.size();
  r.pairs = associate(gt, est, options.max_dt_s);
  const std::size_t n = r.pairs.gt.size();
  if (n < 2)
    throw std::runtime_error(fmt::format(
        "only {} of {} estimate poses lie within the ground truth time span [{:.3f}, {:.3f}] s (max gap {} s); "
        "are the files and their clocks right?",
        n, est.size(), gt.empty() ? 0.0 : gt.front().t_s, gt.empty() ? 0.0 : gt.back().t_s, options.max_dt_s));
  r.duration_s = r.pairs.gt.back().t_s - r.pairs.gt.front().t_s;
  r.gt_length_m = pathLength(r.pairs.gt);
  r.ate = computeAte(r.pairs.gt, r.pairs.est, options.align);
  r.est_aligned = transformed(r.pairs.est, r.ate.alignment);
  r.segment_lengths_m =
      options.segment_lengths_m.empty() ? autoSegmentLengths(r.gt_length_m) : options.segment_lengths_m;
  r.drift = computeDrift(r.pairs.gt, r.est_aligned, r.segment_lengths_m);
  r.rpe = computeRpe(r.pairs.gt, r.est_aligned, options.rpe_delta_s);
  return r;
}

namespace {
nlohmann::ordered_json statsJson(const ErrorStats& s) {
  return {{"count", s.count}, {"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median},
          {"std", s.std},     {"min", s.min},   {"max", s.max}};
}
}  // namespace

std::string reportJson(const EvalReport& r, const std::string& gt_path, const std::string& est_path) {
  using Json = nlohmann::ordered_json;  // keys in the order written, as docs/evaluation.md lists them
  Json rotation = Json::array();
  for (int i = 0; i < 3; ++i)
    rotation.push_back({r.ate.alignment.R(i, 0), r.ate.alignment.R(i, 1), r.ate.alignment.R(i, 2)});
  Json per_length = Json::array();
  for (const auto& seg : r.drift.per_length)
    per_length.push_back({{"length_m", seg.length_m},
                          {"count", seg.count},
                          {"trans_pct", seg.trans_pct},
                          {"rot_deg_per_100m", seg.rot_deg_per_100m}});
  const Json j = {
      {"inputs",
       {{"gt", gt_path},
        {"est", est_path},
        {"gt_poses", r.gt_poses},
        {"est_poses", r.est_poses},
        {"matched", r.pairs.gt.size()},
        {"unmatched", r.pairs.unmatched},
        {"duration_s", r.duration_s},
        {"gt_length_m", r.gt_length_m}}},
      {"options",
       {{"align", toString(r.options.align)},
        {"max_dt_s", r.options.max_dt_s},
        {"rpe_delta_s", r.options.rpe_delta_s}}},
      {"alignment",
       {{"scale", r.ate.alignment.scale},
        {"rotation", rotation},
        {"translation_m", {r.ate.alignment.t.x(), r.ate.alignment.t.y(), r.ate.alignment.t.z()}}}},
      {"ate", {{"trans_m", statsJson(r.ate.trans_m)}, {"rot_deg", statsJson(r.ate.rot_deg)}}},
      {"drift",
       {{"count", r.drift.count},
        {"trans_pct", r.drift.trans_pct},
        {"rot_deg_per_100m", r.drift.rot_deg_per_100m},
        {"segment_lengths_m", r.segment_lengths_m},
        {"per_length", per_length}}},
      {"rpe",
       {{"delta_s", r.rpe.delta_s}, {"trans_m", statsJson(r.rpe.trans_m)}, {"rot_deg", statsJson(r.rpe.rot_deg)}}},
  };
  // NaN and infinities are written as null; invalid UTF-8 in the paths becomes U+FFFD instead of throwing.
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

}  // namespace liwo::eval
