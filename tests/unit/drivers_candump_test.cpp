// candump log reading and writing: every frame kind, bad lines with their numbers, write->read round trips,
// and (when can-utils is installed) can-utils' own parser accepting what we write.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "liwo/drivers/candump.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

CandumpRecord parseOk(const std::string& line) {
  CandumpRecord r;
  std::string why;
  EXPECT_TRUE(parseCandumpLine(line, r, &why)) << line << ": " << why;
  return r;
}

TEST(Candump, ParsesClassicExtendedRemoteFdAndErrorFrames) {
  CandumpRecord r = parseOk("(1436509052.249713) can0 0AA#25B525B525A0258D");
  EXPECT_EQ(r.frame.t_ns, 1436509052249713000);
  EXPECT_EQ(r.iface, "can0");
  EXPECT_EQ(r.frame.id, 0xAAu);
  EXPECT_FALSE(r.frame.extended);
  EXPECT_FALSE(r.frame.fd);
  ASSERT_EQ(r.frame.len, 8);
  EXPECT_EQ(r.frame.data[0], 0x25);
  EXPECT_EQ(r.frame.data[7], 0x8D);

  r = parseOk("(0.000000001) vcan1 1ABCDEF0#0102");
  EXPECT_EQ(r.frame.t_ns, 1);
  EXPECT_TRUE(r.frame.extended);
  EXPECT_EQ(r.frame.id, 0x1ABCDEF0u);
  EXPECT_EQ(r.frame.len, 2);

  r = parseOk("(5.5) can0 123#R");
  EXPECT_EQ(r.frame.t_ns, 5500000000);
  EXPECT_TRUE(r.frame.rtr);
  EXPECT_EQ(r.frame.len, 0);
  r = parseOk("(5.5) can0 123#R6");
  EXPECT_TRUE(r.frame.rtr);
  EXPECT_EQ(r.frame.len, 6);

  r = parseOk("(1.000000) can0 7FF##3" + std::string(128, 'a'));
  EXPECT_TRUE(r.frame.fd);
  EXPECT_EQ(r.frame.fd_flags, 3);
  EXPECT_EQ(r.frame.len, 64);
  EXPECT_EQ(r.frame.data[63], 0xAA);
  r = parseOk("(1.000000) can0 123##0");
  EXPECT_TRUE(r.frame.fd);
  EXPECT_EQ(r.frame.len, 0);

  r = parseOk("(1.000000) can0 20000044#0004000000000000");
  EXPECT_TRUE(r.frame.error);
  EXPECT_FALSE(r.frame.extended);
  EXPECT_EQ(r.frame.id, 0x44u);
  EXPECT_EQ(r.frame.data[1], 0x04);

  r = parseOk("  (1.000000)\tcan0   123#11.22.33  \r");  // blanks, CR, dotted data
  EXPECT_EQ(r.frame.len, 3);
  EXPECT_EQ(r.frame.data[2], 0x33);
  r = parseOk("(1.000000) can0 123#1122334455667788_C");  // len8_dlc suffix
  EXPECT_EQ(r.frame.len, 8);
  r = parseOk("(1.000000) can0 123#00 R");  // candump -x direction column
  EXPECT_EQ(r.frame.len, 1);
}

TEST(Candump, RejectsMalformedLinesWithAReason) {
  const char* bad[] = {
      "",
      "garbage",
      "1.0 can0 123#00",
      "(1.0 can0 123#00",
      "(.5) can0 123#00",
      "(1.) can0 123#00",
      "(1.0123456789) can0 123#00",
      "(99999999999.0) can0 123#00",
      "(1.0)can0 123#00",
      "(1.0) can0",
      "(1.0) can0 12#00",
      "(1.0) can0 800#00",
      "(1.0) can0 1234#00",
      "(1.0) can0 BFFFFFFF#00",
      "(1.0) can0 60000000#00",
      "(1.0) can0 12G#00",
      "(1.0) can0 123#0",
      "(1.0) can0 123#0G",
      "(1.0) can0 123#112233445566778899",
      "(1.0) can0 123##",
      "(1.0) can0 123##X00",
      "(1.0) can0 123#R9",
      "(1.0) can0 123#RR",
      "(1.0) can0 123#11_9",
      "(1.0) can0 123#1122334455667788_3",
      "(1.0) can0 123#00 extra",
      "(1.0) averyveryverylongname0 123#00",
      "(1.0) can0 20000044##000",
  };
  for (const char* line : bad) {
    CandumpRecord r;
    std::string why;
    EXPECT_FALSE(parseCandumpLine(line, r, &why)) << "accepted: " << line;
    EXPECT_FALSE(why.empty()) << line;
  }
  CandumpRecord r;
  EXPECT_FALSE(parseCandumpLine("(1.0) can0 123##1" + std::string(130, '0'), r));  // 65 FD bytes
}

TEST(Candump, ReaderCountsBadLinesAndContinues) {
  std::istringstream in(
      "(1.000000) can0 100#01\n"
      "this is not a frame\n"
      "\n"
      "(2.000000) can0 101#0203\r\n"
      "(3.000000) can0 10#01\n"
      "(4.000000) can1 102#\n");
  CandumpReader reader(in);
  std::vector<CandumpRecord> got;
  CandumpRecord r;
  while (reader.next(r)) got.push_back(r);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[1].frame.id, 0x101u);
  EXPECT_EQ(got[2].iface, "can1");
  EXPECT_EQ(got[2].frame.len, 0);
  EXPECT_EQ(reader.frameCount(), 3);
  EXPECT_EQ(reader.errorCount(), 2);
  ASSERT_EQ(reader.errors().size(), 2u);
  EXPECT_EQ(reader.errors()[0].line, 2);
  EXPECT_EQ(reader.errors()[1].line, 5);
  EXPECT_EQ(reader.lineNumber(), 6);
}

std::vector<CanFrame> randomFrames(size_t n) {
  std::mt19937 rng(3);
  constexpr std::array<uint8_t, 16> kFdLens = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  std::vector<CanFrame> frames;
  for (size_t k = 0; k < n; ++k) {
    CanFrame f;
    f.t_ns = static_cast<int64_t>(rng() % 2000000000) * 1000000 + static_cast<int64_t>(rng() % 1000000) * 1000;
    const unsigned kind = rng() % 5;
    f.extended = kind == 1;
    f.id = f.extended ? rng() & kCanEffMask : rng() & kCanSffMask;
    if (kind == 2) {
      f.rtr = true;
      f.len = static_cast<uint8_t>(rng() % 9);
    } else if (kind == 3) {
      f.fd = true;
      f.fd_flags = static_cast<uint8_t>(rng() % 4);
      f.len = kFdLens[rng() % kFdLens.size()];
    } else if (kind == 4) {
      f.error = true;
      f.id = rng() & 0x1FFu;
      f.len = 8;
    } else {
      f.len = static_cast<uint8_t>(rng() % 9);
    }
    if (!f.rtr)
      for (size_t b = 0; b < f.len; ++b) f.data[b] = static_cast<uint8_t>(rng());
    frames.push_back(f);
  }
  return frames;
}

TEST(Candump, WriteThenReadRoundTrips) {
  const auto frames = randomFrames(500);
  std::ostringstream out;
  CandumpWriter w(out);
  for (const auto& f : frames) w.write(f, f.fd ? "can1" : "vcan0");
  std::istringstream in(out.str());
  CandumpReader reader(in);
  CandumpRecord r;
  size_t k = 0;
  while (reader.next(r)) {
    ASSERT_LT(k, frames.size());
    const CanFrame& f = frames[k];
    SCOPED_TRACE(formatCandumpLine(f, "x"));
    EXPECT_EQ(r.frame.t_ns, f.t_ns);
    EXPECT_EQ(r.frame.id, f.id);
    EXPECT_EQ(r.frame.extended, f.extended);
    EXPECT_EQ(r.frame.rtr, f.rtr);
    EXPECT_EQ(r.frame.fd, f.fd);
    EXPECT_EQ(r.frame.error, f.error);
    EXPECT_EQ(r.frame.fd_flags, f.fd_flags);
    EXPECT_EQ(r.frame.len, f.len);
    EXPECT_EQ(r.frame.data, f.data);
    EXPECT_EQ(r.iface, f.fd ? "can1" : "vcan0");
    ++k;
  }
  EXPECT_EQ(k, frames.size());
  EXPECT_EQ(reader.errorCount(), 0);
}

TEST(Candump, WriterFormatsLikeCandump) {
  CanFrame f;
  f.t_ns = 1436509052249713999;  // truncated to microseconds
  f.id = 0x1A;
  f.len = 2;
  f.data = {0xDE, 0xAD};
  EXPECT_EQ(formatCandumpLine(f, "can0"), "(1436509052.249713) can0 01A#DEAD");
  f.t_ns = 1500;
  f.extended = true;
  EXPECT_EQ(formatCandumpLine(f, "can0"), "(0000000000.000001) can0 0000001A#DEAD");
  f.extended = false;
  f.fd = true;
  f.fd_flags = 1;
  EXPECT_EQ(formatCandumpLine(f, "can0"), "(0000000000.000001) can0 01A##1DEAD");
  f.fd = false;
  f.rtr = true;
  EXPECT_EQ(formatCandumpLine(f, "can0"), "(0000000000.000001) can0 01A#R2");
  f.rtr = false;
  f.error = true;
  f.id = 0x40;
  f.len = 8;
  f.data = {};
  EXPECT_EQ(formatCandumpLine(f, "can0"), "(0000000000.000001) can0 20000040#0000000000000000");
}

// can-utils' log2long parses logs with the same code as canplayer; it must read every line we write.
TEST(Candump, CanUtilsAcceptsWhatWeWrite) {
  const char* tool = "/usr/bin/log2long";
  if (!std::filesystem::exists(tool)) GTEST_SKIP() << "can-utils (log2long) not installed";
  const auto frames = randomFrames(200);
  const auto dir = std::filesystem::temp_directory_path();
  const auto in_path = dir / ("liwo_candump_" + std::to_string(::getpid()) + ".log");
  const auto out_path = dir / ("liwo_candump_" + std::to_string(::getpid()) + ".txt");
  {
    std::ofstream out(in_path);
    CandumpWriter w(out);
    for (const auto& f : frames) w.write(f, "can0");
  }
  const std::string cmd = std::string(tool) + " < " + in_path.string() + " > " + out_path.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream got(out_path);
  std::string line;
  size_t k = 0;
  while (std::getline(got, line)) {
    ASSERT_LT(k, frames.size());
    const CanFrame& f = frames[k];
    char len[16];
    std::snprintf(len, sizeof len, f.fd ? "[%02d]" : "[%d]", f.len);  // log2long pads FD lengths
    EXPECT_NE(line.find(len), std::string::npos) << line;
    EXPECT_EQ(f.error, line.find("ERRORFRAME") != std::string::npos) << line;
    EXPECT_EQ(f.rtr, line.find("remote request") != std::string::npos) << line;
    if (!f.rtr && f.len > 0) {
      char last[8];
      std::snprintf(last, sizeof last, " %02X", f.data[f.len - 1]);
      EXPECT_NE(line.find(last), std::string::npos) << line;
    }
    ++k;
  }
  EXPECT_EQ(k, frames.size());
  std::filesystem::remove(in_path);
  std::filesystem::remove(out_path);
}

TEST(Candump, ReadsTheRealComma2k19Log) {
  LIWO_REQUIRE_SHARED_DATA(path, "comma2k19_rav4/can.log");
  std::ifstream in(path);
  CandumpReader reader(in);
  CandumpRecord r;
  int64_t last_t = 0, wheel = 0;
  bool monotonic = true;
  while (reader.next(r)) {
    monotonic = monotonic && r.frame.t_ns >= last_t;
    last_t = r.frame.t_ns;
    wheel += r.iface == "can0" && r.frame.id == 0xAA;
  }
  EXPECT_EQ(reader.errorCount(), 0);
  EXPECT_EQ(reader.frameCount(), 135468);  // wc -l
  EXPECT_EQ(wheel, 4974);                  // grep -c ' can0 0AA#'
  EXPECT_TRUE(monotonic);
}

}  // namespace
}  // namespace liwo
