// Wheel decoding on the liwo DBC: pulse counters through rollover, speeds in both byte orders, and every
// rejection path (first frame, time backwards, absurd jumps, gaps, counter repeats, bad checksums).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "liwo/drivers/wheel_decoder.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

DbcDatabase liwoDbc() {
  return loadDbc(test::sourceDir() / "config/dbc/liwo_wheel.dbc");
}

WheelDecoderConfig pulseConfig() {
  WheelDecoderConfig c;
  c.message_name = "WHEEL_PULSES";
  c.left_signal = "PULSE_RL";
  c.right_signal = "PULSE_RR";
  c.kind = WheelSignalKind::PulseCounter;
  c.ticks_per_rev = 96;
  c.left_diameter_m = 0.65;
  c.right_diameter_m = 0.66;
  c.counter_signal = "COUNTER";
  c.checksum_signal = "CHECKSUM";
  c.checksum = WheelChecksumKind::LiwoSum8;
  c.track_width_m = 1.6;
  return c;
}

// Simulates the ABS module: continuous wheel travel -> integer pulse counters, message counter, checksum.
struct PulseSim {
  const DbcMessage& m;
  uint32_t bits = 16;
  double ticks_l = 65000.0, ticks_r = 65200.0;  // start near the rollover
  uint64_t msg = 0;
  CanFrame frame(int64_t t_ns) {
    CanFrame f = dbcEmptyFrame(m);
    f.t_ns = t_ns;
    const uint64_t mask = (1ull << bits) - 1;
    EXPECT_TRUE(
        dbcInsertRaw(*m.signal("PULSE_RL"), static_cast<int64_t>(static_cast<uint64_t>(ticks_l) & mask), f));
    EXPECT_TRUE(
        dbcInsertRaw(*m.signal("PULSE_RR"), static_cast<int64_t>(static_cast<uint64_t>(ticks_r) & mask), f));
    EXPECT_TRUE(dbcInsertRaw(*m.signal("COUNTER"), static_cast<int64_t>(msg++ & 0xF), f));
    EXPECT_TRUE(fillLiwoSum8(*m.signal("CHECKSUM"), f));
    return f;
  }
  void drive(double vl, double vr, double dt_s, double tpr, double dl, double dr) {
    ticks_l += vl * dt_s / (std::numbers::pi * dl) * tpr;
    ticks_r += vr * dt_s / (std::numbers::pi * dr) * tpr;
  }
};

void runConstantSpeed(uint32_t counter_bits) {
  const DbcDatabase db = liwoDbc();
  WheelDecoderConfig cfg = pulseConfig();
  cfg.counter_bits = counter_bits;
  WheelDecoder dec(db, cfg);
  EXPECT_EQ(dec.messageId(), 1184u);
  PulseSim sim{*db.message("WHEEL_PULSES"), counter_bits};
  const double vl = 13.9, vr = 14.2, dt = 0.02;
  const int64_t t0 = 1'000'000'000;
  double sum_l = 0, sum_r = 0;
  int n = 0;
  // One pulse is pi*d/96 ~ 2.1 cm: per 20 ms sample that is ~1.07 m/s quantisation.
  const double quantum_mps = std::numbers::pi * 0.66 / 96 / dt;
  EXPECT_FALSE(dec.push(sim.frame(t0)).has_value());  // first frame: nothing to difference against
  for (int k = 1; k <= 500; ++k) {  // 10 s, ~2300 pulses: crosses the 16-bit rollover and many 12-bit ones
    sim.drive(vl, vr, dt, 96, 0.65, 0.66);
    const int64_t t = t0 + static_cast<int64_t>(k) * 20'000'000;
    const auto s = dec.push(sim.frame(t));
    ASSERT_TRUE(s.has_value()) << k;
    EXPECT_EQ(s->t_ns, t - 10'000'000);  // middle of the interval
    EXPECT_NEAR(s->left_mps, vl, quantum_mps);
    EXPECT_NEAR(s->right_mps, vr, quantum_mps);
    sum_l += s->left_mps;
    sum_r += s->right_mps;
    ++n;
  }
  // Over the whole run the quantisation cancels: mean within one pulse over 10 s.
  EXPECT_NEAR(sum_l / n, vl, quantum_mps / n * 1.01);
  EXPECT_NEAR(sum_r / n, vr, quantum_mps / n * 1.01);
  EXPECT_EQ(dec.stats().frames, 501);
  EXPECT_EQ(dec.stats().samples, 500);
  EXPECT_EQ(dec.stats().checksums_seen, 501);
  EXPECT_EQ(dec.stats().checksum_errors, 0);
  EXPECT_EQ(dec.stats().counter_gaps, 0);
  EXPECT_EQ(dec.stats().absurd_jumps, 0);
}

TEST(WheelDecoder, PulseCountersThroughSixteenBitRollover) {
  runConstantSpeed(16);
}
TEST(WheelDecoder, PulseCountersThroughTwelveBitRollover) {
  runConstantSpeed(12);
}

TEST(WheelDecoder, RejectsAndCountsImplausibleFrames) {
  const DbcDatabase db = liwoDbc();
  WheelDecoder dec(db, pulseConfig());
  PulseSim sim{*db.message("WHEEL_PULSES")};
  int64_t t = 5'000'000'000;
  EXPECT_FALSE(dec.push(sim.frame(t)));
  sim.drive(10, 10, 0.02, 96, 0.65, 0.66);
  EXPECT_TRUE(dec.push(sim.frame(t += 20'000'000)));

  // Time going backwards (and standing still): rejected, counted, the previous frame stays the reference.
  EXPECT_FALSE(dec.push(sim.frame(t - 5'000'000)));
  EXPECT_FALSE(dec.push(sim.frame(t)));
  EXPECT_EQ(dec.stats().time_backwards, 2);
  sim.drive(10, 10, 0.02, 96, 0.65, 0.66);
  auto s = dec.push(sim.frame(t += 20'000'000));
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->left_mps, 10, 1.1);
  EXPECT_EQ(dec.stats().counter_gaps, 1);  // one gap: the two rejected frames used up counter values
  EXPECT_EQ(dec.stats().lost_frames, 2);   // ... two of them

  // A counter reset by the ECU: a huge apparent jump, rejected; decoding resumes from there.
  sim.ticks_l += 30000;
  EXPECT_FALSE(dec.push(sim.frame(t += 20'000'000)));
  EXPECT_EQ(dec.stats().absurd_jumps, 1);
  sim.drive(10, 10, 0.02, 96, 0.65, 0.66);
  s = dec.push(sim.frame(t += 20'000'000));
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->left_mps, 10, 1.1);

  // A long gap may hide a rollover: restart without a sample.
  sim.drive(10, 10, 1.0, 96, 0.65, 0.66);
  EXPECT_FALSE(dec.push(sim.frame(t += 1'000'000'000)));
  EXPECT_EQ(dec.stats().gaps_restarted, 1);

  // A corrupted payload fails the checksum and is dropped.
  sim.drive(10, 10, 0.02, 96, 0.65, 0.66);
  CanFrame bad = sim.frame(t += 20'000'000);
  bad.data[0] ^= 0x04;
  EXPECT_FALSE(dec.push(bad));
  EXPECT_EQ(dec.stats().checksum_errors, 1);

  // The same message counter twice: a stale repeat, dropped.
  sim.drive(10, 10, 0.02, 96, 0.65, 0.66);
  CanFrame a = sim.frame(t += 20'000'000);
  EXPECT_TRUE(dec.push(a));
  a.t_ns = (t += 20'000'000);
  fillLiwoSum8(*db.message("WHEEL_PULSES")->signal("CHECKSUM"), a);
  EXPECT_FALSE(dec.push(a));
  EXPECT_EQ(dec.stats().counter_repeats, 1);

  // Short frames and other ids.
  CanFrame shorty = sim.frame(t += 20'000'000);
  shorty.len = 3;
  EXPECT_FALSE(dec.push(shorty));
  EXPECT_EQ(dec.stats().short_frames, 1);
  const int64_t frames_before = dec.stats().frames;
  CanFrame other = sim.frame(t);
  other.id = 0x123;
  EXPECT_FALSE(dec.push(other));
  other.id = 1184;
  other.extended = true;
  EXPECT_FALSE(dec.push(other));
  EXPECT_EQ(dec.stats().frames, frames_before);

  // The clock really jumped back: after three rejected frames the decoder follows it.
  int64_t tb = 1'000'000'000;
  for (int k = 0; k < 3; ++k) EXPECT_FALSE(dec.push(sim.frame(tb += 20'000'000)));
  EXPECT_FALSE(dec.push(sim.frame(tb += 20'000'000)));  // restart frame
  sim.drive(10, 10, 0.02, 96, 0.65, 0.66);
  EXPECT_TRUE(dec.push(sim.frame(tb += 20'000'000)));
}

// A silence longer than the 4-bit message counter's range (a bus-off, a burst of frames the kernel dropped):
// the frames lost are counted from the time at the learned 50 Hz period, not modulo 16, and 15 lost frames
// (the counter back at the same value) are not taken for a repeated frame. A real repeat still is one.
TEST(WheelDecoder, LostFramesBeyondTheCounterRangeAreCountedFromTime) {
  const DbcDatabase db = liwoDbc();
  WheelDecoder dec(db, pulseConfig());
  PulseSim sim{*db.message("WHEEL_PULSES")};
  int64_t t = 1'000'000'000;
  const auto step = [&](int skipped) {  // `skipped` frames never arrive, then one does
    for (int k = 0; k <= skipped; ++k) {
      sim.drive(5, 5, 0.02, 96, 0.65, 0.66);
      t += 20'000'000 + (k % 2 == 0 ? 300'000 : -300'000);  // a little jitter
      if (k < skipped) sim.frame(t);                        // sent, lost: uses up a counter value
    }
    return dec.push(sim.frame(t));
  };
  dec.push(sim.frame(t));
  for (int i = 0; i < 50; ++i) step(0);  // 1 s: the period is learned
  EXPECT_EQ(dec.stats().lost_frames, 0);
  step(100);  // 2 s silent (the counter wrapped six times)
  EXPECT_EQ(dec.stats().lost_frames, 100);
  EXPECT_EQ(dec.stats().counter_gaps, 1);
  for (int i = 0; i < 10; ++i) step(0);
  step(15);  // the counter is back at the previous value: 15 lost, not a repeat
  EXPECT_EQ(dec.stats().lost_frames, 115);
  EXPECT_EQ(dec.stats().counter_repeats, 0);
  step(3);
  EXPECT_EQ(dec.stats().lost_frames, 118);
  // A re-sent stale frame, 20 ms later with the same counter: a repeat, dropped.
  sim.drive(5, 5, 0.02, 96, 0.65, 0.66);
  CanFrame f = sim.frame(t += 20'000'000);
  EXPECT_TRUE(dec.push(f));
  f.t_ns = t + 20'000'000;
  EXPECT_FALSE(dec.push(f));
  EXPECT_EQ(dec.stats().counter_repeats, 1);
  EXPECT_EQ(dec.stats().lost_frames, 118);
}

// A starved receiver gets frames in bursts: 5 frames held back 80 ms, then stamped within microseconds. Timed by
// receive times those intervals read as thousands of m/s (absurd, dropped) or as wrong speeds; timed by counter
// steps at the long-run frame period they are right. A refused frame inside a burst makes a two-step interval.
TEST(WheelDecoder, ReceiveBurstsDoNotChangeTheSpeed) {
  const DbcDatabase db = liwoDbc();
  WheelDecoder dec(db, pulseConfig());
  PulseSim sim{*db.message("WHEEL_PULSES")};
  const double v = 10.0, dt = 0.02;
  const double quantum_mps = std::numbers::pi * 0.66 / 96 / dt;  // one pulse per 20 ms
  int64_t sent_ns = 1'000'000'000;
  dec.push(sim.frame(sent_ns));
  int64_t last_sample_ns = 0;
  int samples = 0, bursts = 0;
  double sum_err = 0.0;
  for (int k = 1; k <= 1500; ++k) {  // 30 s
    sim.drive(v, v, dt, 96, 0.65, 0.66);
    sent_ns += 20'000'000;
    CanFrame f = sim.frame(sent_ns);
    const int in_burst = k % 50;  // once a second after the first 10 s: frames 1-5 arrive with frame 5
    const bool burst = k > 500 && in_burst >= 1 && in_burst <= 5;
    f.t_ns = burst ? sent_ns + (5 - in_burst) * 20'000'000 + in_burst * 4'000 : sent_ns + (k % 3) * 200'000;
    if (burst && in_burst == 3) {
      f.data[0] ^= 0x5A;  // bad checksum: refused, its pulses go into the next interval
      EXPECT_FALSE(dec.push(f).has_value());
      continue;
    }
    const auto s = dec.push(f);
    ASSERT_TRUE(s.has_value()) << k;
    EXPECT_GT(s->t_ns, last_sample_ns) << k;
    last_sample_ns = s->t_ns;
    EXPECT_NEAR(s->left_mps, v, 1.02 * quantum_mps) << k;
    EXPECT_NEAR(s->right_mps, v, 1.02 * quantum_mps) << k;
    sum_err += s->right_mps - v;
    ++samples;
    bursts += burst ? 1 : 0;
  }
  EXPECT_EQ(bursts, 20 * 4);
  EXPECT_EQ(dec.stats().absurd_jumps, 0);
  EXPECT_EQ(dec.stats().checksum_errors, 20);
  EXPECT_EQ(dec.stats().samples, samples);
  EXPECT_GE(dec.stats().nominal_intervals, samples - 260);  // receive times only until 256 steps are known
  EXPECT_NEAR(sum_err / samples, 0.0, 0.01);                // no bias: the distance travelled is kept
}

// Without a message counter only receive times can time the pulses.
TEST(WheelDecoder, WithoutAMessageCounterIntervalsAreReceiveTimes) {
  const DbcDatabase db = liwoDbc();
  WheelDecoderConfig cfg = pulseConfig();
  cfg.counter_signal.clear();
  WheelDecoder dec(db, cfg);
  PulseSim sim{*db.message("WHEEL_PULSES")};
  int64_t t = 1'000'000'000;
  dec.push(sim.frame(t));
  for (int k = 0; k < 400; ++k) {
    sim.drive(5, 5, 0.02, 96, 0.65, 0.66);
    ASSERT_TRUE(dec.push(sim.frame(t += 20'000'000)).has_value());
  }
  sim.drive(5, 5, 0.04, 96, 0.65, 0.66);
  const auto s = dec.push(sim.frame(t += 40'000'000));  // one frame lost: 40 ms by the receive times
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(s->right_mps, 5.0, std::numbers::pi * 0.66 / 96 / 0.04 * 1.01);
  EXPECT_EQ(dec.stats().nominal_intervals, 0);
}

TEST(WheelDecoder, BigEndianSignedSpeeds) {
  const DbcDatabase db = liwoDbc();
  const DbcMessage& m = *db.message("WHEEL_SPEEDS_BE");
  WheelDecoderConfig cfg;
  cfg.message_id = 1185;
  cfg.left_signal = "SPEED_RL";
  cfg.right_signal = "SPEED_RR";
  cfg.kind = WheelSignalKind::Speed;
  cfg.unit = WheelSpeedUnit::Kmh;
  cfg.counter_signal = "COUNTER";
  cfg.checksum_signal = "CHECKSUM";
  cfg.checksum = WheelChecksumKind::LiwoSum8;
  cfg.track_width_m = 1.5;
  cfg.max_speed_mps = 60.0;
  WheelDecoder dec(db, cfg);
  CanFrame f = dbcEmptyFrame(m);
  f.t_ns = 42;
  ASSERT_TRUE(dbcEncode(*m.signal("SPEED_RL"), -12.34, f));
  ASSERT_TRUE(dbcEncode(*m.signal("SPEED_RR"), 100.5, f));
  ASSERT_TRUE(dbcEncode(*m.signal("COUNTER"), 3, f));
  ASSERT_TRUE(fillLiwoSum8(*m.signal("CHECKSUM"), f));
  // Big-endian layout by hand: -1234 = 0xFB2E in bytes 0-1, 10050 = 0x2742 in bytes 2-3, counter in byte 6.
  EXPECT_EQ(f.data[0], 0xFB);
  EXPECT_EQ(f.data[1], 0x2E);
  EXPECT_EQ(f.data[2], 0x27);
  EXPECT_EQ(f.data[3], 0x42);
  EXPECT_EQ(f.data[6], 0x03);
  EXPECT_EQ(f.data[7], (0xA1 + 0x04 + 8 + 0xFB + 0x2E + 0x27 + 0x42 + 0x03) & 0xFF);
  const auto s = dec.push(f);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->t_ns, 42);
  EXPECT_NEAR(s->left_mps, -12.34 / 3.6, 1e-12);
  EXPECT_NEAR(s->right_mps, 100.5 / 3.6, 1e-12);
  EXPECT_NEAR(dec.yawRateRadps(*s), (100.5 + 12.34) / 3.6 / 1.5, 1e-12);

  // An absurd speed is rejected.
  f.t_ns = 100;
  ASSERT_TRUE(dbcEncode(*m.signal("SPEED_RR"), 327.0, f));
  ASSERT_TRUE(dbcEncode(*m.signal("COUNTER"), 4, f));
  ASSERT_TRUE(fillLiwoSum8(*m.signal("CHECKSUM"), f));
  EXPECT_FALSE(dec.push(f));
  EXPECT_EQ(dec.stats().absurd_jumps, 1);
}

TEST(WheelDecoder, DirectionSignalsMakeReversingNegative) {
  const DbcDatabase db = parseDbc(R"(BO_ 903 PUL: 6 ABS
 SG_ RL : 16|8@1+ (0.5,0) [0|127.5] "pulse count" X
 SG_ RR : 24|8@1+ (0.5,0) [0|127.5] "pulse count" X
 SG_ DIR_RL : 36|2@1+ (1,0) [0|3] "" X
 SG_ DIR_RR : 38|2@1+ (1,0) [0|3] "" X
)");
  const DbcMessage& m = *db.message(903);
  WheelDecoderConfig c;
  c.message_id = 903;
  c.left_signal = "RL";
  c.right_signal = "RR";
  c.ticks_per_rev = 48;
  c.left_diameter_m = c.right_diameter_m = 0.6;
  c.left_direction_signal = "DIR_RL";
  c.right_direction_signal = "DIR_RR";
  c.reverse_value = 2;
  WheelDecoder dec(db, c);
  const double pulse_m = std::numbers::pi * 0.6 / 48;
  auto frame = [&](int64_t t_ms, int pulses, int dir_l, int dir_r) {
    CanFrame f = dbcEmptyFrame(m);
    f.t_ns = t_ms * 1'000'000;
    EXPECT_TRUE(dbcInsertRaw(*m.signal("RL"), pulses & 0xFF, f));
    EXPECT_TRUE(dbcInsertRaw(*m.signal("RR"), pulses & 0xFF, f));
    EXPECT_TRUE(dbcInsertRaw(*m.signal("DIR_RL"), dir_l, f));
    EXPECT_TRUE(dbcInsertRaw(*m.signal("DIR_RR"), dir_r, f));
    return f;
  };
  EXPECT_FALSE(dec.push(frame(0, 250, 1, 1)));
  auto s = dec.push(frame(100, 254, 1, 1));  // 4 pulses forward in 0.1 s
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->left_mps, 4 * pulse_m / 0.1, 1e-9);
  s = dec.push(frame(200, 259, 2, 1));  // 5 pulses across the rollover, left wheel reversing
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->left_mps, -5 * pulse_m / 0.1, 1e-9);
  EXPECT_NEAR(s->right_mps, 5 * pulse_m / 0.1, 1e-9);
  CanFrame shorty = frame(300, 260, 2, 2);
  shorty.len = 4;  // the direction bits are in byte 4
  EXPECT_FALSE(dec.push(shorty));
  EXPECT_EQ(dec.stats().short_frames, 1);
}

TEST(WheelDecoder, BadConfigurationsAreRefusedWithTheirName) {
  const DbcDatabase db = liwoDbc();
  auto expectThrow = [&](WheelDecoderConfig c, const std::string& needle) {
    try {
      WheelDecoder d(db, c);
      ADD_FAILURE() << "accepted, expected: " << needle;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  WheelDecoderConfig c = pulseConfig();
  c.message_name = "NOPE";
  expectThrow(c, "NOPE");
  c = pulseConfig();
  c.message_name.clear();
  c.message_id = 77;
  expectThrow(c, "77");
  c = pulseConfig();
  c.right_signal = "PULSE_XX";
  expectThrow(c, "PULSE_XX");
  c = pulseConfig();
  c.counter_signal = "CNT";
  expectThrow(c, "CNT");
  c = pulseConfig();
  c.ticks_per_rev = 0;
  expectThrow(c, "ticks_per_rev");
  c = pulseConfig();
  c.left_diameter_m = -1;
  expectThrow(c, "diameter");
  c = pulseConfig();
  c.counter_bits = 17;
  expectThrow(c, "counter_bits");
  c = pulseConfig();
  c.checksum_signal = "COUNTER";  // 4 bits: not a checksum byte
  expectThrow(c, "LiwoSum8");
  c = pulseConfig();
  c.left_direction_signal = "DIR_X";
  expectThrow(c, "DIR_X");
}

}  // namespace
}  // namespace liwo
