// liwo-run: the estimator offline over a recorded data set; writes a TUM trajectory and a per-sweep timing CSV.
//   liwo-run --input PATH [--format auto|recording|kitti|kaist|nclt] [--config FILE] [--mode lidar|lio|liwo]
//            --output TRAJ.tum [--timing TIMING.csv]
// Exit codes: 0 ok, 1 runtime error (bad input file, nothing estimated), 2 usage / configuration error.
#include <fmt/core.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>

#include "liwo/core/estimator.hpp"
#include "liwo/tools/estimator_config_yaml.hpp"
#include "liwo/tools/kitti.hpp"

namespace {

int64_t steadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void progress(std::size_t done, std::size_t total, const liwo::SweepResult& r) {
  constexpr int kWidth = 40;
  const int filled = total > 0 ? static_cast<int>(kWidth * done / total) : kWidth;
  std::fprintf(stderr, "\r[%s%s] %zu/%zu  %-12s %6.1f ms",
               std::string(static_cast<std::size_t>(filled), '#').c_str(),
               std::string(static_cast<std::size_t>(kWidth - filled), '.').c_str(), done, total,
               std::string(liwo::statusName(r.status)).c_str(), 1e-6 * static_cast<double>(r.report.total_ns));
  std::fflush(stderr);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Run the liwo estimator offline over a data set"};
  std::string input, format = "auto", config_file, mode_name, output, timing;
  app.add_option("--input", input, "Data set folder or file")->required();
  app.add_option("--format", format, "Input format")
      ->check(CLI::IsMember({"auto", "recording", "kitti", "kaist", "nclt"}));
  app.add_option("--config", config_file, "Estimator YAML config");
  app.add_option("--mode", mode_name, "Override the config's mode")
      ->check(CLI::IsMember({"lidar", "lio", "liwo"}));
  app.add_option("--output", output, "TUM trajectory to write (t x y z qx qy qz qw, t = sweep end)")->required();
  app.add_option("--timing", timing, "Per-sweep timing CSV to write");
  CLI11_PARSE(app, argc, argv);

  liwo::EstimatorConfig cfg;
  try {
    if (!config_file.empty()) cfg = liwo::tools::loadEstimatorConfig(config_file);
  } catch (const std::exception& e) {
    fmt::print(stderr, "liwo-run: config error: {}\n", e.what());
    return 2;
  }
  if (!mode_name.empty()) cfg.mode = *liwo::parseMode(mode_name);

  if (format == "auto") {
    if (liwo::tools::isKittiSequence(input)) {
      format = "kitti";
    } else {
      fmt::print(stderr,
                 "liwo-run: cannot tell the format of '{}' (supported now: a KITTI sequence folder with "
                 "velodyne/*.bin); pass --format\n",
                 input);
      return 2;
    }
  }
  if (format != "kitti") {
    fmt::print(stderr, "liwo-run: format '{}' is not yet supported (supported: kitti)\n", format);
    return 2;
  }

  try {
    const liwo::tools::KittiSequence seq = liwo::tools::openKitti(input);
    if (seq.scans.empty()) throw std::runtime_error(input + ": no scans");
    std::ofstream traj(output);
    if (!traj) throw std::runtime_error(output + ": cannot open for writing");
    std::ofstream csv;
    if (!timing.empty()) {
      csv.open(timing);
      if (!csv) throw std::runtime_error(timing + ": cannot open for writing");
      csv << "t,total_ms,preprocess_ms,associate_ms,solve_ms,map_update_ms,accepted,status,residuals,"
             "outer_iterations,solver_iterations,degeneracy,final_cost,budget_exceeded\n";
    }
    traj << "# liwo-run " << liwo::modeName(cfg.mode) << " on " << input << ": t x y z qx qy qz qw\n";
    liwo::Estimator est(cfg, steadyNowNs);
    const bool tty = isatty(STDERR_FILENO) != 0;
    std::size_t accepted = 0;
    for (std::size_t k = 0; k < seq.scans.size(); ++k) {
      const liwo::Sweep sweep = liwo::tools::readKittiScan(seq.scans[k], seq.t_ns[k], k);
      const liwo::SweepResult r = est.processSweep(sweep);
      const double t_s = 1e-9 * static_cast<double>(sweep.t_end_ns);
      const auto ms = [](int64_t ns) { return 1e-6 * static_cast<double>(ns); };
      if (r.accepted) {
        ++accepted;
        const liwo::NavState& x = r.state.end;
        traj << fmt::format("{:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f}\n", t_s, x.p.x(), x.p.y(),
                            x.p.z(), x.q.x(), x.q.y(), x.q.z(), x.q.w());
      } else {
        fmt::print(stderr, "{}liwo-run: scan {} rejected: {}\n", tty ? "\n" : "", seq.scans[k].filename().string(),
                   liwo::rejectReasonName(r.reason));
      }
      if (csv.is_open()) {
        const liwo::SweepReport& p = r.report;
        csv << fmt::format("{:.9f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{},{},{},{},{},{:.3f},{:.6g},{}\n", t_s,
                           ms(p.total_ns), ms(p.preprocess_ns), ms(p.associate_ns), ms(p.solve_ns),
                           ms(p.map_update_ns), r.accepted ? 1 : 0, liwo::statusName(r.status), p.residuals,
                           p.outer_iterations, p.solver_iterations, p.degeneracy_min_eigenvalue, p.final_cost,
                           p.budget_exceeded ? 1 : 0);
      }
      if (tty) progress(k + 1, seq.scans.size(), r);
    }
    if (tty) std::fprintf(stderr, "\n");
    traj.flush();
    if (!traj) throw std::runtime_error(output + ": write failed");
    const liwo::EstimatorCounters& c = est.counters();
    fmt::print(stderr, "liwo-run: {} of {} sweeps estimated ({} rejected, {} degraded, {} over budget) -> {}\n",
               accepted, seq.scans.size(), c.sweeps_rejected, c.degraded_sweeps, c.budget_stops, output);
    if (accepted == 0) throw std::runtime_error("no sweep could be estimated");
  } catch (const std::exception& e) {
    fmt::print(stderr, "liwo-run: error: {}\n", e.what());
    return 1;
  }
  return 0;
}
