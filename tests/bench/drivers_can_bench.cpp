// CAN decoding costs per frame: DBC signal extraction in both byte orders, the wheel decoder, candump lines.
#include <benchmark/benchmark.h>

#include <string>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/wheel_decoder.hpp"

namespace {

const liwo::DbcDatabase& liwoDbc() {
  static const liwo::DbcDatabase db = liwo::loadDbc(std::string(LIWO_SOURCE_DIR) + "/config/dbc/liwo_wheel.dbc");
  return db;
}

liwo::CanFrame frameOf(const liwo::DbcMessage& m) {
  liwo::CanFrame f = liwo::dbcEmptyFrame(m);
  for (uint8_t k = 0; k < f.len; ++k) f.data[k] = static_cast<uint8_t>(0x5A ^ (k * 37));
  return f;
}

void BM_DbcDecodeIntel16(benchmark::State& state) {
  const liwo::DbcMessage& m = *liwoDbc().message("WHEEL_PULSES");
  const liwo::DbcSignal& s = *m.signal("PULSE_RR");
  const liwo::CanFrame f = frameOf(m);
  for (auto _ : state) benchmark::DoNotOptimize(liwo::dbcDecode(m, s, f));
}
BENCHMARK(BM_DbcDecodeIntel16);

void BM_DbcDecodeMotorola16Signed(benchmark::State& state) {
  const liwo::DbcMessage& m = *liwoDbc().message("WHEEL_SPEEDS_BE");
  const liwo::DbcSignal& s = *m.signal("SPEED_RR");
  const liwo::CanFrame f = frameOf(m);
  for (auto _ : state) benchmark::DoNotOptimize(liwo::dbcDecode(m, s, f));
}
BENCHMARK(BM_DbcDecodeMotorola16Signed);

void BM_DbcEncodeMotorola16Signed(benchmark::State& state) {
  const liwo::DbcMessage& m = *liwoDbc().message("WHEEL_SPEEDS_BE");
  const liwo::DbcSignal& s = *m.signal("SPEED_RR");
  liwo::CanFrame f = frameOf(m);
  double v = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(liwo::dbcEncode(s, v, f));
    v = v > 200 ? 0 : v + 0.37;
  }
}
BENCHMARK(BM_DbcEncodeMotorola16Signed);

// The whole wheel path for one frame: matching, two counters, message counter, checksum, speed.
void BM_WheelDecoderPulseFrame(benchmark::State& state) {
  const liwo::DbcDatabase& db = liwoDbc();
  const liwo::DbcMessage& m = *db.message("WHEEL_PULSES");
  liwo::WheelDecoderConfig c;
  c.message_name = "WHEEL_PULSES";
  c.left_signal = "PULSE_RL";
  c.right_signal = "PULSE_RR";
  c.ticks_per_rev = 96;
  c.left_diameter_m = c.right_diameter_m = 0.65;
  c.counter_signal = "COUNTER";
  c.checksum_signal = "CHECKSUM";
  c.checksum = liwo::WheelChecksumKind::LiwoSum8;
  liwo::WheelDecoder dec(db, c);
  liwo::CanFrame f = liwo::dbcEmptyFrame(m);
  int64_t ticks = 0, counter = 0;
  for (auto _ : state) {
    f.t_ns += 20'000'000;
    ticks += 29;
    liwo::dbcInsertRaw(*m.signal("PULSE_RL"), ticks & 0xFFFF, f);
    liwo::dbcInsertRaw(*m.signal("PULSE_RR"), (ticks + 3) & 0xFFFF, f);
    liwo::dbcInsertRaw(*m.signal("COUNTER"), counter++ & 0xF, f);
    liwo::fillLiwoSum8(*m.signal("CHECKSUM"), f);
    benchmark::DoNotOptimize(dec.push(f));
  }
  if (dec.stats().samples + 1 < static_cast<int64_t>(state.iterations())) state.SkipWithError("frames rejected");
}
BENCHMARK(BM_WheelDecoderPulseFrame);

void BM_CandumpParseLine(benchmark::State& state) {
  const std::string line = "(1436509052.249713) can0 0AA#25B525B525A0258D";
  liwo::CandumpRecord r;
  for (auto _ : state) benchmark::DoNotOptimize(liwo::parseCandumpLine(line, r));
}
BENCHMARK(BM_CandumpParseLine);

}  // namespace
