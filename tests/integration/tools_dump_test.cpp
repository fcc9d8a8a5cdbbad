// liwo-dump's two command lines, run as a user would, on the real captures.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;

fs::path tool() { return fs::path(LIWO_BINARY_DIR) / "tools" / "liwo-dump"; }

int run(const std::string& args) { return std::system((tool().string() + " " + args + " 2>/dev/null").c_str()); }

std::vector<std::vector<std::string>> readCsv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

TEST(LiwoDump, CanWheelSpeedsReproduceTheReferenceCsv) {
  LIWO_REQUIRE_SHARED_DATA(data, "comma2k19_rav4");
  const fs::path out = fs::temp_directory_path() / "liwo_dump_can_test.csv";
  const std::string args = "--can " + (data / "can.log").string() + " --dbc " +
                           (data.parent_path() / "dbc/_toyota_2017.dbc").string() +
                           " --signals WHEEL_SPEED_FL,WHEEL_SPEED_FR,WHEEL_SPEED_RL,WHEEL_SPEED_RR --csv " + out.string();
  ASSERT_EQ(run(args), 0);
  const auto got = readCsv(out);
  const auto ref = readCsv(data / "wheel_speeds.csv");
  ASSERT_EQ(got.size(), ref.size());
  ASSERT_EQ(got[0], (std::vector<std::string>{"t_s", "WHEEL_SPEED_FL", "WHEEL_SPEED_FR", "WHEEL_SPEED_RL",
                                              "WHEEL_SPEED_RR"}));
  for (size_t r = 1; r < got.size(); ++r) {
    ASSERT_EQ(got[r].size(), 5u) << "row " << r;
    EXPECT_NEAR(std::stod(got[r][0]), std::stod(ref[r][0]), 1e-6) << "row " << r;
    for (int c = 1; c <= 4; ++c)  // DBC unit is km/h; the reference is m/s rounded to 1e-6
      EXPECT_NEAR(std::stod(got[r][c]) / 3.6, std::stod(ref[r][c]), 1e-6) << "row " << r << " col " << c;
  }
  fs::remove(out);
}

TEST(LiwoDump, PcapSweepsAreWrittenAsCsv) {
  LIWO_REQUIRE_SHARED_DATA(pcap, "velodyne/nebula_vlp16_dual.pcap");
  const fs::path dir = fs::temp_directory_path() / "liwo_dump_pcap_test";
  fs::remove_all(dir);
  ASSERT_EQ(run("--pcap " + pcap.string() + " --sweeps-csv " + dir.string() + " --skip-partial"), 0);
  int sweeps = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const auto rows = readCsv(e.path());
    ASSERT_GT(rows.size(), 10000u) << e.path();  // a dual-return VLP-16 rotation has ~15k returns
    EXPECT_EQ(rows[0], (std::vector<std::string>{"x", "y", "z", "intensity", "ring", "t_ns"}));
    for (size_t r = 1; r < rows.size(); ++r) {
      ASSERT_EQ(rows[r].size(), 6u);
      EXPECT_LT(std::stoi(rows[r][4]), 16);
    }
    ++sweeps;
  }
  EXPECT_EQ(sweeps, 3);  // 4 rotations in the capture, the first and last cut by its start and end
  fs::remove_all(dir);
}

TEST(LiwoDump, BadArgumentsFailWithNonZeroStatus) {
  EXPECT_NE(run("--can /nonexistent.log --dbc /nonexistent.dbc --signals A --csv /tmp/x.csv"), 0);
  EXPECT_NE(run(""), 0);
}

}  // namespace
