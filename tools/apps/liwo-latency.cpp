// liwo-latency: the latency report of a liwod run from its per-sweep CSV (logging.latency_csv): per-stage and
// end-to-end percentiles, deadline misses, outcomes, CPU time per sweep; optional JSON, histogram and timeline
// (figures drawn by the matplotlib script liwo-plot, docs/plotting.md).
// The last line of the output is machine-readable: "e2e_p50_ms=.. e2e_p99_ms=.. e2e_max_ms=.. deadline_misses=N
// sweeps=N".
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>

#include "liwo/tools/latency_report.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Latency report of a liwod run from its latency CSV (logging.latency_csv)"};
  std::string csv_path, json_path, histogram_path, timeline_path;
  double deadline_ms = 100.0;
  app.add_option("--csv", csv_path, "liwod's latency CSV")->required();
  app.add_option("--deadline-ms", deadline_ms, "count sweeps whose end-to-end latency exceeds this")
      ->capture_default_str();
  app.add_option("--json", json_path, "write the report to this JSON file");
  app.add_option("--histogram,--png-histogram", histogram_path,
                 "end-to-end latency histogram: PNG, or SVG when the name ends in .svg (drawn by liwo-plot, "
                 "needs python3-matplotlib)");
  app.add_option("--timeline,--png-timeline", timeline_path,
                 "latency and CPU time per sweep over time: PNG, or SVG when the name ends in .svg (liwo-plot)");
  CLI11_PARSE(app, argc, argv);

  try {
    using namespace liwo::latency;
    if (!(deadline_ms > 0.0) || !std::isfinite(deadline_ms))
      throw std::invalid_argument("--deadline-ms must be > 0");
    const auto rows = readCsv(csv_path);
    const Report r = analyse(rows, deadline_ms);
    fmt::print("latency CSV: {}\n{}", csv_path, reportText(r));
    if (!json_path.empty()) {
      std::ofstream f(json_path, std::ios::binary);
      f << reportJson(r, csv_path);
      f.close();
      if (!f) throw std::runtime_error(json_path + ": cannot write JSON report");
      fmt::print("JSON report: {}\n", json_path);
    }
    // The figures last: when the plotter is missing the report and the JSON are already out, and the summary
    // line is still the last line of the output.
    std::string plot_error;
    if (!histogram_path.empty() || !timeline_path.empty()) {
      try {
        const auto samples = writeFigures(histogram_path, timeline_path, rows, deadline_ms);
        fmt::print("figure data: {}\n", samples.string());
        if (!histogram_path.empty()) fmt::print("histogram: {}\n", histogram_path);
        if (!timeline_path.empty()) fmt::print("timeline: {}\n", timeline_path);
      } catch (const std::exception& e) {
        plot_error = e.what();
      }
    }
    fmt::print("{}\n", summaryLine(r));
    std::fflush(stdout);
    if (!plot_error.empty()) {
      fmt::print(stderr, "liwo-latency: error: --histogram/--timeline: {}\n", plot_error);
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    fmt::print(stderr, "liwo-latency: error: {}\n", e.what());
    return 1;
  }
}
