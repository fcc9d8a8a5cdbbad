#include "liwo/tools/metrics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "liwo/tools/json.hpp"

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
void statsJson(json::Writer& w, std::string_view name, const ErrorStats& s) {
  w.key(name).beginObject();
  w.field("count", static_cast<uint64_t>(s.count));
  w.field("rmse", s.rmse).field("mean", s.mean).field("median", s.median);
  w.field("std", s.std).field("min", s.min).field("max", s.max);
  w.endObject();
}
}  // namespace

std::string reportJson(const EvalReport& r, const std::string& gt_path, const std::string& est_path) {
  json::Writer w;
  w.beginObject();
  w.key("inputs").beginObject();
  w.field("gt", gt_path).field("est", est_path);
  w.field("gt_poses", static_cast<uint64_t>(r.gt_poses)).field("est_poses", static_cast<uint64_t>(r.est_poses));
  w.field("matched", static_cast<uint64_t>(r.pairs.gt.size()));
  w.field("unmatched", static_cast<uint64_t>(r.pairs.unmatched));
  w.field("duration_s", r.duration_s).field("gt_length_m", r.gt_length_m);
  w.endObject();
  w.key("options").beginObject();
  w.field("align", toString(r.options.align)).field("max_dt_s", r.options.max_dt_s);
  w.field("rpe_delta_s", r.options.rpe_delta_s);
  w.endObject();
  w.key("alignment").beginObject();
  w.field("scale", r.ate.alignment.scale);
  w.key("rotation").beginArray();
  for (int i = 0; i < 3; ++i) {
    w.beginArray();
    for (int j = 0; j < 3; ++j) w.value(r.ate.alignment.R(i, j));
    w.endArray();
  }
  w.endArray();
  w.key("translation_m").beginArray();
  for (int i = 0; i < 3; ++i) w.value(r.ate.alignment.t(i));
  w.endArray();
  w.endObject();
  w.key("ate").beginObject();
  statsJson(w, "trans_m", r.ate.trans_m);
  statsJson(w, "rot_deg", r.ate.rot_deg);
  w.endObject();
  w.key("drift").beginObject();
  w.field("count", static_cast<uint64_t>(r.drift.count));
  w.field("trans_pct", r.drift.trans_pct).field("rot_deg_per_100m", r.drift.rot_deg_per_100m);
  w.key("segment_lengths_m").beginArray();
  for (double L : r.segment_lengths_m) w.value(L);
  w.endArray();
  w.key("per_length").beginArray();
  for (const auto& seg : r.drift.per_length) {
    w.beginObject();
    w.field("length_m", seg.length_m).field("count", static_cast<uint64_t>(seg.count));
    w.field("trans_pct", seg.trans_pct).field("rot_deg_per_100m", seg.rot_deg_per_100m);
    w.endObject();
  }
  w.endArray();
  w.endObject();
  w.key("rpe").beginObject();
  w.field("delta_s", r.rpe.delta_s);
  statsJson(w, "trans_m", r.rpe.trans_m);
  statsJson(w, "rot_deg", r.rpe.rot_deg);
  w.endObject();
  w.endObject();
  return w.str();
}

}  // namespace liwo::eval
