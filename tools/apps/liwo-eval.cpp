// liwo-eval: accuracy of an estimated trajectory against ground truth (both TUM files): ATE after alignment,
// KITTI-style drift, RPE over a time delta; optional JSON report and plot (drawn by the matplotlib script
// liwo-plot, docs/plotting.md). The last line of the output is machine-readable: "ATE_RMSE_m=<v> RPE_pct=<v> ...".
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include "liwo/tools/line_parser.hpp"
#include "liwo/tools/metrics.hpp"
#include "liwo/tools/plot_script.hpp"
#include "liwo/tools/trajectory.hpp"

namespace {

using namespace liwo;

std::vector<double> parseSegments(const std::string& list) {
  std::vector<double> out;
  for (std::string_view f : text::splitFields(list)) {
    double v = 0.0;
    if (!text::parseDouble(f, v) || !(v > 0.0))
      throw std::invalid_argument("--segments: '" + std::string(f) + "' is not a positive length in metres");
    out.push_back(v);
  }
  if (out.empty()) throw std::invalid_argument("--segments: no length given");
  return out;
}

std::string lengthsText(const std::vector<double>& lengths) {
  std::string s;
  for (double L : lengths) s += (s.empty() ? "" : ",") + fmt::format("{:g}", L);
  return s.empty() ? "(none)" : s;
}

std::string statsText(const eval::ErrorStats& s, int decimals) {
  return fmt::format("rmse {0:.{5}f}  mean {1:.{5}f}  median {2:.{5}f}  std {3:.{5}f}  max {4:.{5}f}", s.rmse,
                     s.mean, s.median, s.std, s.max, decimals);
}

// The data of the figure next to it (P.gt-matched.tum: the ground truth at the estimate's times, P.aligned.tum:
// the aligned estimate; both usable with evo or any TUM tool), then liwo-plot draws it.
void writePlot(const std::string& path, const eval::EvalReport& r) {
  const auto gt = plot::sidecar(path, ".gt-matched.tum");
  const auto est = plot::sidecar(path, ".aligned.tum");
  eval::writeTum(gt, r.pairs.gt);
  eval::writeTum(est, r.est_aligned);
  fmt::print("plot data: {} {}\n", gt.string(), est.string());
  plot::run({"trajectory", "--gt", gt.string(), "--est", est.string(), "--out", path, "--align",
             eval::toString(r.options.align)});
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Accuracy of an estimated trajectory against ground truth (TUM files: t x y z qx qy qz qw)"};
  std::string gt_path, est_path, json_path, plot_path, align = "se3", segments;
  double max_dt_s = 0.25, rpe_dt_s = 1.0;
  app.add_option("--gt", gt_path, "ground-truth trajectory (TUM)")->required();
  app.add_option("--est", est_path, "estimated trajectory (TUM)")->required();
  app.add_option("--json", json_path, "write every metric to this JSON file");
  app.add_option("--plot", plot_path,
                 "top view and error over time: PNG, or SVG when the name ends in .svg (drawn by liwo-plot, "
                 "needs python3-matplotlib; writes P.aligned.tum and P.gt-matched.tum beside it)");
  app.add_option("--align", align, "alignment before ATE: se3, sim3 or none")->capture_default_str();
  app.add_option("--max-dt", max_dt_s, "largest ground-truth gap (s) to interpolate across")
      ->capture_default_str();
  app.add_option("--segments", segments,
                 "drift segment lengths in m, e.g. 10,20,50 (default: KITTI 100..800 m, "
                 "or shorter lengths that fit the sequence)");
  app.add_option("--rpe-dt", rpe_dt_s, "time delta (s) of the RPE")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    eval::EvalOptions opt;
    opt.align = eval::parseAlignMode(align);
    if (!(max_dt_s > 0.0) || !std::isfinite(max_dt_s)) throw std::invalid_argument("--max-dt must be > 0");
    if (!(rpe_dt_s > 0.0) || !std::isfinite(rpe_dt_s)) throw std::invalid_argument("--rpe-dt must be > 0");
    opt.max_dt_s = max_dt_s;
    opt.rpe_delta_s = rpe_dt_s;
    if (!segments.empty()) opt.segment_lengths_m = parseSegments(segments);

    const eval::Trajectory gt = eval::readTum(gt_path);
    const eval::Trajectory est = eval::readTum(est_path);
    const eval::EvalReport r = eval::evaluate(gt, est, opt);

    const auto& a = r.ate.alignment;
    fmt::print("ground truth: {} ({} poses)\nestimate:     {} ({} poses)\n", gt_path, gt.size(), est_path,
               est.size());
    fmt::print("matched {} poses ({} unmatched, max gap {} s) over {:.2f} s and {:.1f} m of ground truth\n",
               r.pairs.gt.size(), r.pairs.unmatched, opt.max_dt_s, r.duration_s, r.gt_length_m);
    fmt::print("alignment {}: scale {:.6f}, rotation {:.3f} deg, translation ({:.3f}, {:.3f}, {:.3f}) m\n",
               eval::toString(opt.align), a.scale, Eigen::AngleAxisd(a.R).angle() * 180.0 / M_PI, a.t.x(), a.t.y(),
               a.t.z());
    fmt::print("ATE translation [m]:   {}\n", statsText(r.ate.trans_m, 4));
    fmt::print("ATE rotation [deg]:    {}\n", statsText(r.ate.rot_deg, 3));
    fmt::print("RPE {:g} s translation [m]: {}\n", r.rpe.delta_s, statsText(r.rpe.trans_m, 4));
    fmt::print("RPE {:g} s rotation [deg]:  {}\n", r.rpe.delta_s, statsText(r.rpe.rot_deg, 3));
    fmt::print("drift over segments {} m: {:.3f} % and {:.4f} deg/100m ({} segments)\n",
               lengthsText(r.segment_lengths_m), r.drift.trans_pct, r.drift.rot_deg_per_100m, r.drift.count);
    for (const auto& seg : r.drift.per_length)
      fmt::print("  {:>8g} m: {:8.3f} %  {:8.4f} deg/100m  ({} segments)\n", seg.length_m, seg.trans_pct,
                 seg.rot_deg_per_100m, seg.count);
    if (r.drift.count == 0) fmt::print("  no segment fits the matched path; pass shorter --segments\n");

    if (!json_path.empty()) {
      std::ofstream f(json_path, std::ios::binary);
      f << eval::reportJson(r, gt_path, est_path);
      f.close();
      if (!f) throw std::runtime_error(json_path + ": cannot write JSON report");
      fmt::print("JSON report: {}\n", json_path);
    }
    // The plot last: when the plotter is missing, the metrics and the JSON are already out, and the result line
    // is still the last line of the output.
    std::string plot_error;
    if (!plot_path.empty()) {
      try {
        writePlot(plot_path, r);
        fmt::print("plot: {}\n", plot_path);
      } catch (const std::exception& e) {
        plot_error = e.what();
      }
    }
    fmt::print("ATE_RMSE_m={:.6f} RPE_pct={:.6f} RPE_deg_per_100m={:.6f} ATE_rot_deg={:.6f} matched={}\n",
               r.ate.trans_m.rmse, r.drift.trans_pct, r.drift.rot_deg_per_100m, r.ate.rot_deg.rmse,
               r.pairs.gt.size());
    std::fflush(stdout);
    if (!plot_error.empty()) {
      fmt::print(stderr, "liwo-eval: error: --plot {}: {}\n", plot_path, plot_error);
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    fmt::print(stderr, "liwo-eval: error: {}\n", e.what());
    return 1;
  }
}
