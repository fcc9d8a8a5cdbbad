// A simulated recording read back through the drivers' decoders matches what the simulator meant to write.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>

#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"
#include "liwo/tools/trajectory.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;

class RecordingReaderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One folder per process: CTest runs each case as its own process, possibly in parallel.
    dir_ = fs::temp_directory_path() / ("liwo_recording_reader_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    sim::SimOptions opt;
    opt.seed = 7;
    opt.duration_s = 4.0;
    opt.out_dir = dir_;
    opt.dbc_path = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
    opt.generator = "recording reader test";
    sim::runSimulation(sim::loadScene("urban_loop"), opt);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path RecordingReaderTest::dir_;

TEST_F(RecordingReaderTest, ImuAndWheelStreamsAreComplete) {
  RecordingReader r(dir_);
  const double imu_rate = r.manifest().imu.rate_hz;
  ASSERT_GT(r.imu().size(), 2u);
  const double imu_span_s = 1e-9 * static_cast<double>(r.imu().back().t_ns - r.imu().front().t_ns);
  EXPECT_NEAR(static_cast<double>(r.imu().size()), imu_rate * imu_span_s + 1, 2.0);
  EXPECT_EQ(r.stats().imu.malformed, 0u);
  EXPECT_EQ(r.stats().imu.lost, 0u);
  for (size_t i = 1; i < r.imu().size(); ++i) ASSERT_GT(r.imu()[i].t_ns, r.imu()[i - 1].t_ns);
  // Standing still first: gravity only.
  EXPECT_NEAR(r.imu().front().acc_mps2.norm(), 9.80665, 0.2);

  ASSERT_GT(r.wheel().size(), 10u);
  EXPECT_EQ(r.stats().wheel.checksum_errors, 0);
  EXPECT_EQ(r.stats().wheel.counter_gaps, 0);
  // Wheel speed follows the ground-truth speed (finite differences of the TUM positions).
  const eval::Trajectory gt = eval::readTum(dir_ / "ground_truth.tum");
  int compared = 0;
  for (const WheelSample& w : r.wheel()) {
    const double t = 1e-9 * static_cast<double>(w.t_ns);
    auto it =
        std::lower_bound(gt.begin(), gt.end(), t, [](const eval::StampedPose& p, double x) { return p.t_s < x; });
    if (it == gt.begin() || it == gt.end() || std::next(it) == gt.end()) continue;
    const auto& a = *std::prev(it);
    const auto& b = *std::next(it);
    const double v = (b.p - a.p).norm() / (b.t_s - a.t_s);
    EXPECT_NEAR(w.speedMps(), v, 0.25) << "t=" << t;  // 96-tick encoder at 50 Hz quantises to ~0.2 m/s
    ++compared;
  }
  EXPECT_GT(compared, 100);
}

TEST_F(RecordingReaderTest, SweepsAreTenHertzWithPointTimesInside) {
  RecordingReader r(dir_);
  Sweep s;
  int n = 0;
  int64_t prev_end = 0;
  while (r.nextSweep(s)) {
    ASSERT_FALSE(s.points.empty());
    EXPECT_GT(s.t_end_ns, s.t_begin_ns);
    if (n > 0) {
      EXPECT_GE(s.t_begin_ns, prev_end);
    }
    for (const Point& p : s.points) {
      ASSERT_GE(p.t_ns, s.t_begin_ns);
      ASSERT_LE(p.t_ns, s.t_end_ns);
      ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
    }
    // IMU covers the sweep.
    EXPECT_LE(r.imu().front().t_ns, s.t_begin_ns);
    EXPECT_GE(r.imu().back().t_ns + 10'000'000, s.t_end_ns);
    prev_end = s.t_end_ns;
    ++n;
  }
  EXPECT_NEAR(n, 40, 2);  // 4 s at 600 rpm
  EXPECT_EQ(r.stats().lidar.bad_size + r.stats().lidar.wrong_model + r.stats().lidar.bad_block, 0u);
}

TEST_F(RecordingReaderTest, RotationsAreCutWhereAsked) {
  // By default a rotation's first and last points meet at 0 deg (the LiDAR's +x, ahead); asked for 180 deg they
  // meet behind, for 90 deg to the right (clockwise).
  for (const std::optional<double> cut :
       {std::optional<double>{}, std::optional<double>{180.0}, std::optional<double>{90.0}}) {
    RecordingReader r(dir_, 1, cut);
    const double want = cut.value_or(0.0);
    EXPECT_NEAR(r.cutAzimuthDeg(), want, 1e-9);
    Sweep s;
    ASSERT_TRUE(r.nextSweep(s));  // the partial first one
    int whole = 0;
    while (r.nextSweep(s) && whole < 5) {
      const auto azimuth = [](const Point& p) {
        const double a = -std::atan2(static_cast<double>(p.y), static_cast<double>(p.x)) * 180.0 / M_PI;
        return a < 0.0 ? a + 360.0 : a;
      };
      const auto first = std::min_element(s.points.begin(), s.points.end(),
                                          [](const Point& a, const Point& b) { return a.t_ns < b.t_ns; });
      const auto last = std::max_element(s.points.begin(), s.points.end(),
                                         [](const Point& a, const Point& b) { return a.t_ns < b.t_ns; });
      EXPECT_NEAR(std::remainder(azimuth(*first) - want, 360.0), 0.0, 1.0) << whole;
      EXPECT_NEAR(std::remainder(azimuth(*last) - want, 360.0), 0.0, 1.0) << whole;
      ++whole;
    }
    EXPECT_EQ(whole, 5);
  }
}

TEST(RecordingReader, MissingFolderIsAClearError) {
  EXPECT_THROW(RecordingReader("/nonexistent/recording"), std::runtime_error);
}

}  // namespace
}  // namespace liwo
