// The re-encoder at scale: whole simulated rotations (real Velodyne packets decoded by RecordingReader) go through
// import::PointPacketizer and the decoder again, and come back point for point within the stated quantisation.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/tools/import.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/sim_config.hpp"
#include "liwo/tools/sim_recorder.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;

double rangeOf(const Point& p) {
  return std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
}

class ImportSim : public ::testing::TestWithParam<const char*> {};

TEST_P(ImportSim, DecodedRotationsSurviveReEncoding) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("liwo_import_sim_{}_{}", ::getpid(), GetParam());
  fs::remove_all(dir);
  sim::SimOptions o;
  o.duration_s = 1.0;  // 10 rotations
  o.out_dir = dir;
  o.dbc_path = fs::path(LIWO_SOURCE_DIR) / "config/dbc/liwo_wheel.dbc";
  const sim::SimConfig cfg = sim::loadScene(GetParam());  // urban_loop: VLP-16, hills: HDL-32E
  sim::runSimulation(cfg, o);

  RecordingReader rec(dir);
  const velodyne::DecoderConfig dc = lidarDecoderConfig(rec.manifest().lidar);
  import::PointPacketizer pk(dc.model, rec.manifest().lidar.rpm);
  velodyne::PacketDecoder dec(dc);
  std::vector<Point> in, out;
  const auto emit = [&](const import::EncodedPacket& p) {
    ASSERT_TRUE(dec.decode(p.bytes, p.capture_t_ns, out).has_value());
  };
  Sweep s;
  while (rec.nextSweep(s)) {
    in.insert(in.end(), s.points.begin(), s.points.end());
    pk.add(s.points, emit);
  }
  pk.finish(emit);
  fs::remove_all(dir);

  ASSERT_GT(in.size(), 10'000u);
  const import::PacketizerStats& st = pk.stats();
  EXPECT_EQ(st.points_in, in.size());
  EXPECT_EQ(st.late + st.out_of_range + st.collisions + st.moved, 0u);
  ASSERT_EQ(out.size(), in.size());
  const double res = velodyne::distanceResolutionM(dc.model);
  double max_dr = 0, max_dxyz = 0;
  int64_t max_dt = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    max_dr = std::max(max_dr, std::abs(rangeOf(out[i]) - rangeOf(in[i])));
    max_dxyz = std::max(max_dxyz, (out[i].xyz() - in[i].xyz()).norm() / std::max(1.0, rangeOf(in[i])));
    max_dt = std::max(max_dt, std::abs(out[i].t_ns - in[i].t_ns));
    if (out[i].ring != in[i].ring)
      ADD_FAILURE() << "point " << i << ": ring " << out[i].ring << " vs " << in[i].ring;
  }
  // Grid input: only float rounding of the decoded positions and the microsecond stamps remain.
  EXPECT_LE(max_dr, 0.5 * res + 1e-4);
  EXPECT_LE(max_dxyz, 5e-4);  // metres per metre of range: < 0.03 deg
  EXPECT_LE(max_dt, 2'000);
  RecordProperty("max_dr_m", std::to_string(max_dr));
  RecordProperty("max_dt_ns", std::to_string(max_dt));
}

INSTANTIATE_TEST_SUITE_P(Scenes, ImportSim, ::testing::Values("urban_loop", "hills"));

}  // namespace
}  // namespace liwo
