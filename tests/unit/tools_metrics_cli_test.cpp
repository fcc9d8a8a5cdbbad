// liwo-eval end to end: the exact command line, the machine-readable last line, the JSON and plot files (PNG and
// SVG drawn by liwo-plot), and clear failures: file and line on bad input, what to install without the plotter.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "figure_files.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;

struct CliResult {
  int rc = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class EvalCli : public ::testing::Test {
 protected:
  void SetUp() override {
    bin_ = fs::path(LIWO_BINARY_DIR) / "tools" / "liwo-eval";
    ASSERT_TRUE(fs::exists(bin_)) << bin_ << " not built (build the liwo-eval target)";
    dir_ = fs::temp_directory_path() / ("liwo_eval_cli_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    eval::Trajectory gt, est;
    for (int i = 0; i <= 400; ++i) {  // 40 s, 4 m/s along a gentle S-curve
      const double t = 0.1 * i;
      eval::StampedPose g;
      g.t_s = 1000.0 + t;
      g.p = Eigen::Vector3d(4.0 * t, 20.0 * std::sin(0.05 * t), 0.0);
      const double yaw = std::atan2(std::cos(0.05 * t), 4.0);  // heading of the curve
      g.q = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
      gt.push_back(g);
      eval::StampedPose e = g;
      e.p = 1.02 * g.p;  // 2 % scale error
      if (i % 2 == 0) est.push_back(e);
    }
    eval::writeTum(dir_ / "gt.tum", gt);
    eval::writeTum(dir_ / "est.tum", est);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CliResult run(const std::string& args) { return runWithEnv("", args); }
  // With environment assignments (VAR=value ...) before the command.
  CliResult runWithEnv(const std::string& env, const std::string& args) {
    const std::string cmd =
        env + " " + bin_.string() + " " + args + " >" + (dir_ / "out").string() + " 2>" + (dir_ / "err").string();
    const int status = std::system(cmd.c_str());
    CliResult r;
    r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(dir_ / "out");
    r.err = slurp(dir_ / "err");
    return r;
  }
  std::string p(const std::string& name) const { return (dir_ / name).string(); }

  fs::path bin_, dir_;
};

std::string lastLine(const std::string& s) {
  std::string line, last;
  std::istringstream in(s);
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last;
}

double valueOf(const std::string& line, const std::string& key) {
  const auto at = line.find(key + "=");
  if (at == std::string::npos) return NAN;
  return std::stod(line.substr(at + key.size() + 1));
}

TEST_F(EvalCli, SummaryJsonAndPlots) {
  const CliResult r = run("--gt " + p("gt.tum") + " --est " + p("est.tum") +
                          " --align none --segments 20,40 --json " + p("r.json") + " --plot " + p("plot.png"));
  ASSERT_EQ(r.rc, 0) << r.err;
  const std::string last = lastLine(r.out);
  EXPECT_EQ(last.rfind("ATE_RMSE_m=", 0), 0u) << last;
  EXPECT_NE(last.find(" RPE_pct="), std::string::npos) << last;
  EXPECT_NEAR(valueOf(last, "RPE_pct"), 2.0, 0.1);
  EXPECT_GT(valueOf(last, "ATE_RMSE_m"), 1.0);  // unaligned 2 % of up to 160 m
  const std::string json = slurp(p("r.json"));
  EXPECT_NE(json.find("\"ate\""), std::string::npos);
  EXPECT_NE(json.find("\"segment_lengths_m\": [\n      20.0,\n      40.0\n    ]"), std::string::npos) << json;
  const test::PngSize png = test::pngSize(slurp(p("plot.png")));
  EXPECT_TRUE(png.valid);
  EXPECT_EQ(png.width, 1000u);  // 10 x 11.8 inches at 100 dpi
  EXPECT_EQ(png.height, 1180u);
  EXPECT_NE(r.out.find("plot: " + p("plot.png")), std::string::npos) << r.out;
  // The figure's data beside it: the matched ground truth and the aligned estimate, one pose per matched pair.
  EXPECT_EQ(eval::readTum(p("plot.gt-matched.tum")).size(), 201u);
  EXPECT_EQ(eval::readTum(p("plot.aligned.tum")).size(), 201u);

  const CliResult s =
      run("--gt " + p("gt.tum") + " --est " + p("est.tum") + " --align sim3 --plot " + p("plot.svg"));
  ASSERT_EQ(s.rc, 0) << s.err;
  EXPECT_LT(valueOf(lastLine(s.out), "ATE_RMSE_m"), 1e-3);  // Sim(3) removes a pure scale error
  EXPECT_LT(valueOf(lastLine(s.out), "RPE_pct"), 1e-3);
  EXPECT_TRUE(test::isSvg(slurp(p("plot.svg"))));
}

// Without the plotter: exit 1 with what to install, after the metrics, the JSON and the result line.
TEST_F(EvalCli, MissingPlotterFailsClearlyAndKeepsTheOtherOutputs) {
  const std::string args =
      " --gt " + p("gt.tum") + " --est " + p("est.tum") + " --json " + p("r.json") + " --plot " + p("plot.png");
  const auto expectClearFailure = [&](const CliResult& r, const std::string& what) {
    EXPECT_EQ(r.rc, 1) << what;
    EXPECT_NE(r.err.find("liwo-eval: error: --plot " + p("plot.png") + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("apt-get install python3-matplotlib python3-numpy"), std::string::npos) << r.err;
    EXPECT_EQ(lastLine(r.out).rfind("ATE_RMSE_m=", 0), 0u) << r.out;
    EXPECT_NE(slurp(p("r.json")).find("\"rpe\""), std::string::npos);  // the whole report
    EXPECT_FALSE(fs::exists(p("plot.png")));
    fs::remove(p("r.json"));
  };
  expectClearFailure(runWithEnv("LIWO_PLOT_SCRIPT=" + p("nowhere/liwo-plot"), args),
                     "the plot script " + p("nowhere/liwo-plot") + " is missing");
  expectClearFailure(runWithEnv("LIWO_PYTHON=" + p("no-python3"), args),
                     "cannot run the Python interpreter " + p("no-python3"));
  // An interpreter without matplotlib: a package of that name that fails to import, first on its path.
  fs::create_directories(dir_ / "hide" / "matplotlib");
  std::ofstream(dir_ / "hide" / "matplotlib" / "__init__.py") << "raise ImportError('hidden by the test')\n";
  const CliResult hidden = runWithEnv("PYTHONPATH=" + p("hide"), args);
  expectClearFailure(hidden, "cannot import matplotlib or numpy");
  EXPECT_NE(hidden.err.find("liwo-plot: error: the plots need matplotlib and numpy"), std::string::npos)
      << hidden.err;
}

TEST_F(EvalCli, GarbageLineNamesFileAndLine) {
  std::ofstream(p("bad.tum")) << "# t x y z qx qy qz qw\n1000.0 0 0 0 0 0 0 1\n1000.1 0 0 zero 0 0 0 1\n";
  const CliResult r = run("--gt " + p("gt.tum") + " --est " + p("bad.tum"));
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find(p("bad.tum") + ":3:"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("ATE_RMSE_m="), std::string::npos);
}

TEST_F(EvalCli, BadOptionsAndMissingFilesFailClearly) {
  const std::string base = "--gt " + p("gt.tum") + " --est " + p("est.tum");
  CliResult r = run(base + " --align se4");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("se3, sim3 or none"), std::string::npos) << r.err;
  r = run(base + " --segments 10,x");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("--segments"), std::string::npos) << r.err;
  r = run(base + " --max-dt -1");
  EXPECT_NE(r.rc, 0);
  r = run("--gt " + p("missing.tum") + " --est " + p("est.tum"));
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("missing.tum"), std::string::npos) << r.err;
  r = run("--est " + p("est.tum"));  // --gt is required
  EXPECT_NE(r.rc, 0);
  r = run(base + " --json /nonexistent_dir_liwo/r.json");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("r.json"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace liwo
