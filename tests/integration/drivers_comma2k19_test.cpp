// Real data end to end: the comma2k19 RAV4 candump log decoded with opendbc's Toyota DBC must reproduce the
// recording's own wheel_speeds.csv (Motorola signals), and Hyundai's little-endian WHL_PUL11 pulse counters must
// survive encode -> candump text -> decode -> wheel speeds.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/wheel_decoder.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

struct CsvRow {
  std::string t;
  double v[4];  // fl fr rl rr
  std::string text[4];
};

std::vector<CsvRow> readWheelCsv(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);  // header
  std::vector<CsvRow> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    CsvRow r;
    std::getline(ss, r.t, ',');
    for (int k = 0; k < 4; ++k) {
      std::getline(ss, r.text[k], ',');
      r.v[k] = std::stod(r.text[k]);
    }
    rows.push_back(r);
  }
  return rows;
}

std::string timeText(int64_t t_ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%lld.%06lld", static_cast<long long>(t_ns / 1000000000),
                static_cast<long long>((t_ns % 1000000000) / 1000));
  return buf;
}

TEST(Comma2k19, ToyotaWheelSpeedsReproduceTheRecordedCsv) {
  LIWO_REQUIRE_SHARED_DATA(log_path, "comma2k19_rav4/can.log");
  LIWO_REQUIRE_SHARED_DATA(csv_path, "comma2k19_rav4/wheel_speeds.csv");
  LIWO_REQUIRE_SHARED_DATA(dbc_path, "dbc/_toyota_2017.dbc");
  const DbcDatabase db = loadDbc(dbc_path);
  const DbcMessage* ws = db.message(0xAA);
  ASSERT_NE(ws, nullptr);
  const char* names[4] = {"WHEEL_SPEED_FL", "WHEEL_SPEED_FR", "WHEEL_SPEED_RL", "WHEEL_SPEED_RR"};
  const DbcSignal* sig[4];
  for (int k = 0; k < 4; ++k) ASSERT_NE(sig[k] = ws->signal(names[k]), nullptr) << names[k];

  WheelDecoderConfig cfg;
  cfg.message_name = "WHEEL_SPEEDS";
  cfg.left_signal = "WHEEL_SPEED_RL";
  cfg.right_signal = "WHEEL_SPEED_RR";
  cfg.kind = WheelSignalKind::Speed;
  cfg.unit = WheelSpeedUnit::Kmh;
  WheelDecoder dec(db, cfg);

  const std::vector<CsvRow> rows = readWheelCsv(csv_path);
  ASSERT_EQ(rows.size(), 4974u);
  std::ifstream in(log_path);
  CandumpReader reader(in);
  CandumpRecord r;
  size_t row = 0, text_equal = 0;
  double max_err = 0.0, max_err_decoder = 0.0;
  while (reader.next(r)) {
    if (r.iface != "can0" || !dec.matches(r.frame)) continue;
    ASSERT_LT(row, rows.size());
    const CsvRow& want = rows[row];
    ASSERT_EQ(timeText(r.frame.t_ns), want.t) << "row " << row;
    for (int k = 0; k < 4; ++k) {
      const auto kmh = dbcDecode(*ws, *sig[k], r.frame);
      ASSERT_TRUE(kmh.has_value());
      const double mps = *kmh / 3.6;
      max_err = std::max(max_err, std::abs(mps - want.v[k]));
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.6f", mps);
      text_equal += want.text[k] == buf;
    }
    const auto s = dec.push(r.frame);
    ASSERT_TRUE(s.has_value()) << "row " << row;
    EXPECT_EQ(s->t_ns, r.frame.t_ns);
    max_err_decoder =
        std::max({max_err_decoder, std::abs(s->left_mps - want.v[2]), std::abs(s->right_mps - want.v[3])});
    ++row;
  }
  EXPECT_EQ(reader.errorCount(), 0);
  EXPECT_EQ(row, rows.size());
  EXPECT_EQ(dec.stats().samples, static_cast<int64_t>(rows.size()));
  EXPECT_EQ(dec.stats().time_backwards + dec.stats().absurd_jumps + dec.stats().short_frames, 0);
  // The CSV holds 6 decimals: every value must print identically and differ by at most half a unit there.
  EXPECT_EQ(text_equal, 4 * rows.size());
  EXPECT_LE(max_err, 5.000001e-7);
  EXPECT_LE(max_err_decoder, 5.000001e-7);
  std::printf(
      "comma2k19: %zu rows x 4 wheels compared, %zu printed identically, max |err| %.3g m/s "
      "(decoder rear wheels %.3g)\n",
      row, text_equal, max_err, max_err_decoder);
}

TEST(Comma2k19, HyundaiPulseCountersRoundTripThroughTheWheelDecoder) {
  LIWO_REQUIRE_SHARED_DATA(dbc_path, "dbc/hyundai_can.dbc");
  const DbcDatabase db = loadDbc(dbc_path);
  const DbcMessage* m = db.message(903);
  ASSERT_NE(m, nullptr);
  ASSERT_EQ(m->name, "WHL_PUL11");
  const DbcSignal& rl = *m->signal("WHL_PUL_RL");
  const DbcSignal& rr = *m->signal("WHL_PUL_RR");
  ASSERT_EQ(rl.order, DbcByteOrder::Intel);
  ASSERT_EQ(rl.bit_length, 8u);

  WheelDecoderConfig cfg;
  cfg.message_id = 903;
  cfg.left_signal = "WHL_PUL_RL";
  cfg.right_signal = "WHL_PUL_RR";
  cfg.kind = WheelSignalKind::PulseCounter;  // 8-bit counters: roll over every 256 pulses
  cfg.ticks_per_rev = 48;
  cfg.left_diameter_m = 0.66;
  cfg.right_diameter_m = 0.665;
  cfg.checksum_signal = "WHL_PUL_Chksum";  // Hyundai's algorithm is not ours: only counted
  WheelDecoder dec(db, cfg);

  // Encode a drive (accelerating, then a left turn) into frames, through candump text, into the decoder.
  std::stringstream log;
  CandumpWriter writer(log);
  double ticks_l = 250, ticks_r = 10;
  std::vector<std::pair<double, double>> truth;  // mean speed of each 20 ms interval
  const int n = 1500;
  for (int k = 0; k <= n; ++k) {
    const double t = k * 0.02;
    if (k > 0) {
      const double v = 5.0 + 0.5 * t;            // 5 -> 20 m/s
      const double yaw = k > n / 2 ? 0.1 : 0.0;  // rad/s
      const double vl = v - 0.8 * yaw, vr = v + 0.8 * yaw;
      ticks_l += vl * 0.02 / (std::numbers::pi * 0.66) * 48;
      ticks_r += vr * 0.02 / (std::numbers::pi * 0.665) * 48;
      truth.emplace_back(vl, vr);
    }
    CanFrame f = dbcEmptyFrame(*m);
    f.t_ns = 100'000'000'000 + static_cast<int64_t>(k) * 20'000'000;
    // Physical value in the DBC's unit (0.5 per raw step): the raw counter is the rolling pulse count.
    ASSERT_TRUE(dbcEncode(rl, 0.5 * static_cast<double>(static_cast<uint64_t>(ticks_l) % 256), f));
    ASSERT_TRUE(dbcEncode(rr, 0.5 * static_cast<double>(static_cast<uint64_t>(ticks_r) % 256), f));
    ASSERT_TRUE(dbcEncode(*m->signal("WHL_PUL_Chksum"), k % 256, f));
    writer.write(f, "can0");
  }
  CandumpReader reader(log);
  CandumpRecord r;
  double sum_l = 0, sum_r = 0, true_l = 0, true_r = 0, max_err = 0;
  size_t k = 0;
  while (reader.next(r)) {
    const auto s = dec.push(r.frame);
    if (!s) continue;
    ASSERT_LT(k, truth.size());
    const double quantum = std::numbers::pi * 0.665 / 48 / 0.02;  // one pulse per interval, ~2.2 m/s
    EXPECT_NEAR(s->left_mps, truth[k].first, quantum);
    EXPECT_NEAR(s->right_mps, truth[k].second, quantum);
    max_err = std::max(max_err, std::abs(s->left_mps - truth[k].first));
    sum_l += s->left_mps;
    sum_r += s->right_mps;
    true_l += truth[k].first;
    true_r += truth[k].second;
    ++k;
  }
  EXPECT_EQ(k, truth.size());
  EXPECT_EQ(reader.errorCount(), 0);
  EXPECT_EQ(dec.stats().checksums_seen, n + 1);
  EXPECT_EQ(dec.stats().absurd_jumps, 0);
  // Distance travelled agrees to within one pulse per wheel (~4 cm) over 30 s.
  EXPECT_NEAR(sum_l * 0.02, true_l * 0.02, std::numbers::pi * 0.66 / 48 * 1.01);
  EXPECT_NEAR(sum_r * 0.02, true_r * 0.02, std::numbers::pi * 0.665 / 48 * 1.01);
  std::printf(
      "hyundai WHL_PUL11: %zu samples, per-sample max |err| %.3f m/s (pulse quantisation), distance "
      "error L %.4f m R %.4f m\n",
      k, max_err, std::abs(sum_l - true_l) * 0.02, std::abs(sum_r - true_r) * 0.02);
}

}  // namespace
}  // namespace liwo
