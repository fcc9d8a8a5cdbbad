// liwo-replay's fault injection: every fault kind counted exactly, and seen as such by the receivers' decoders
// (IMU datagrams, the wheel decoder), gaps and clock jumps on replay time. The recording is written by the
// fixture (tools_replay_fixture.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "tools_replay_fixture.hpp"

namespace liwo::replay {
namespace {

using namespace replay_test;

TEST_F(ReplayRecording, ImuFaultsAreCountedExactlyAndSeenByTheReceiversDecoder) {
  Options o = options();
  o.loop = true;  // 10 loops: 2000 datagrams
  parseOnly("imu", o);
  o.faults.seed = 7;
  o.faults.drop_imu = 0.1;
  o.faults.dup_imu = 0.05;
  o.faults.reorder_imu = 0.05;
  o.faults.corrupt_imu = 0.03;
  o.faults.nan_imu = 0.02;
  const RecordingManifest m = loadManifest(dir_);
  const auto run_plan = [&](uint64_t seed, FaultCounts& c) {
    Options oo = o;
    oo.faults.seed = seed;
    Planner p(oo, m, dir_ / "manifest.yaml");
    std::vector<std::vector<uint8_t>> out;
    Packet x;
    while (true) {
      c = p.faults();  // before the call that crosses into loop 11 (which draws for loop 11's datagrams)
      if (!p.next(x) || p.loopsStarted() > 10) break;
      out.push_back(x.bytes);
    }
    return out;
  };
  FaultCounts c1, c2, c3;
  const auto a = run_plan(7, c1);
  const auto b = run_plan(7, c2);
  const auto d = run_plan(8, c3);
  EXPECT_EQ(a, b) << "the same seed must inject the same faults";
  EXPECT_NE(a, d);
  EXPECT_EQ(c1.imu_dropped, c2.imu_dropped);
  EXPECT_EQ(c1.imu_nan, c2.imu_nan);
  // Each kind near its probability over 2000 draws (the reorder partner is forced clean, hence a bit fewer).
  EXPECT_NEAR(static_cast<double>(c1.imu_dropped), 200.0, 45.0);
  EXPECT_NEAR(static_cast<double>(c1.imu_duplicated), 100.0, 35.0);
  EXPECT_NEAR(static_cast<double>(c1.imu_reordered), 100.0, 35.0);
  EXPECT_NEAR(static_cast<double>(c1.imu_corrupted), 60.0, 25.0);
  EXPECT_NEAR(static_cast<double>(c1.imu_nan), 40.0, 20.0);
  EXPECT_EQ(a.size(), 2000 - c1.imu_dropped + c1.imu_duplicated);
  ImuStream s;
  for (const auto& bytes : a) s.push(bytes);
  const ImuStreamStats& st = s.stats();
  EXPECT_EQ(st.decodeErrors(ImuDecodeError::BadCrc), c1.imu_corrupted);
  EXPECT_EQ(st.decodeErrors(ImuDecodeError::NonFinite), c1.imu_nan);
  EXPECT_EQ(st.duplicates, c1.imu_duplicated);
  EXPECT_EQ(st.reordered, c1.imu_reordered);
  EXPECT_EQ(st.lost, c1.imu_dropped + c1.imu_corrupted + c1.imu_nan);
  EXPECT_EQ(st.accepted, 2000 - c1.imu_dropped - c1.imu_corrupted - c1.imu_nan - c1.imu_reordered);
  Options too_much = o;
  too_much.faults.drop_imu = 0.9;
  EXPECT_THROW(plan(too_much), std::invalid_argument);
}

TEST_F(ReplayRecording, GapsAndClockJumpFollowReplayTime) {
  Options o = options();
  o.faults.lidar_gap = parseTimeWindow("0.2:0.3", "--lidar-gap");
  o.faults.wheel_gap = parseTimeWindow("0.5:0.1", "--wheel-gap");
  parseClockJump("imu:0.4:3600", o.faults);
  FaultCounts c;
  const auto pk = plan(o, &c);
  const auto ev = events();
  const int64_t begin = ev.front().t_ns;
  uint64_t lidar_in_gap = 0, wheel_in_gap = 0, imu_after = 0;
  for (const Event& e : ev) {
    const double t = 1e-9 * static_cast<double>(e.t_ns - begin);
    if ((e.stream == Stream::Lidar || e.stream == Stream::LidarPosition) && t >= 0.2 && t < 0.5) ++lidar_in_gap;
    if (e.stream == Stream::Wheel && t >= 0.5 && t < 0.6) ++wheel_in_gap;
    if (e.stream == Stream::Imu && t >= 0.4) ++imu_after;
  }
  EXPECT_GT(lidar_in_gap, 200u);
  EXPECT_EQ(c.lidar_gap_dropped, lidar_in_gap);
  EXPECT_EQ(c.wheel_gap_dropped, wheel_in_gap);
  EXPECT_EQ(c.wheel_gap_dropped, 5u);
  EXPECT_EQ(c.clock_jumped, imu_after);
  EXPECT_EQ(pk.size(), ev.size() - lidar_in_gap - wheel_in_gap);
  for (const Packet& q : pk) {
    const double t = 1e-9 * static_cast<double>(q.deadline_ns);
    if (q.stream == Stream::Lidar) {
      EXPECT_FALSE(t >= 0.2 && t < 0.5);
    }
    if (q.stream == Stream::Wheel) {
      EXPECT_FALSE(t >= 0.5 && t < 0.6);
    }
    if (q.stream == Stream::Imu) {
      const auto d = decodeImuDatagram(q.bytes);
      ASSERT_TRUE(d.has_value());
      const int64_t unshifted = kT0 + (static_cast<int64_t>(d->seq) - kImuFirstSeq) * 5'000'000;
      EXPECT_EQ(d->t_ns - unshifted, t >= 0.4 ? 3'600'000'000'000 : 0);
    }
  }
  FaultPlan bad;
  EXPECT_THROW(parseClockJump("wheel:1:1", bad), std::invalid_argument);
  EXPECT_THROW(parseClockJump("imu:1", bad), std::invalid_argument);
  EXPECT_THROW(parseTimeWindow("1:0", "--lidar-gap"), std::invalid_argument);
  EXPECT_THROW(parseTimeWindow("x:1", "--lidar-gap"), std::invalid_argument);
}

TEST_F(ReplayRecording, WheelChecksumAndCounterFaultsAreRejectedByTheWheelDecoder) {
  const RecordingManifest m = loadManifest(dir_);
  const DbcDatabase db = loadDbc(dir_ / "liwo_wheel.dbc");
  const auto decode = [&](const std::vector<Packet>& pk) {
    WheelDecoderConfig wc;
    wc.message_name = "WHEEL_PULSES";
    wc.left_signal = "PULSE_RL";
    wc.right_signal = "PULSE_RR";
    wc.counter_signal = "COUNTER";
    wc.checksum_signal = "CHECKSUM";
    wc.checksum = WheelChecksumKind::LiwoSum8;
    wc.ticks_per_rev = 96;
    wc.left_diameter_m = wc.right_diameter_m = 0.65;
    WheelDecoder dec(db, wc);
    for (const Packet& q : of(pk, Stream::Wheel)) dec.push(q.frame);
    return dec.stats();
  };
  const WheelDecoderStats clean = decode(plan(options()));
  EXPECT_EQ(clean.checksum_errors + clean.counter_gaps + clean.absurd_jumps, 0);
  Options o = options();
  o.faults.bad_wheel_checksum = 0.2;
  o.faults.seed = 3;
  FaultCounts c;
  const WheelDecoderStats bad = decode(plan(o, &c));
  EXPECT_GT(c.wheel_bad_checksum, 0u);
  EXPECT_EQ(static_cast<uint64_t>(bad.checksum_errors), c.wheel_bad_checksum);
  Options j = options();
  j.faults.wheel_counter_jump_s = 0.5;
  FaultCounts cj;
  const WheelDecoderStats jumped = decode(plan(j, &cj));
  EXPECT_EQ(cj.wheel_counter_jumped, 25u);  // frames at 0.5 s .. 0.98 s
  EXPECT_EQ(jumped.checksum_errors, 0) << "the checksum is recomputed after the jump";
  EXPECT_EQ(jumped.counter_gaps, 1);
  EXPECT_EQ(jumped.absurd_jumps, 1);
  (void)m;
}

WheelDecoderStats decodeWheels(const fs::path& dbc, const std::vector<Packet>& pk,
                               std::vector<WheelSample>* samples = nullptr) {
  WheelDecoderConfig wc;
  wc.message_name = "WHEEL_PULSES";
  wc.left_signal = "PULSE_RL";
  wc.right_signal = "PULSE_RR";
  wc.counter_signal = "COUNTER";
  wc.checksum_signal = "CHECKSUM";
  wc.checksum = WheelChecksumKind::LiwoSum8;
  wc.ticks_per_rev = 96;
  wc.left_diameter_m = wc.right_diameter_m = 0.65;
  WheelDecoder dec(loadDbc(dbc), wc);
  for (const Packet& q : pk) {
    if (q.stream != Stream::Wheel) continue;
    const auto s = dec.push(q.frame);
    if (s && samples != nullptr) samples->push_back(*s);
  }
  return dec.stats();
}

TEST_F(ReplayRecording, RepeatedWheelCountersAreExactlyTheDecodersCounterRepeats) {
  for (const uint64_t seed : {1u, 2u, 7u}) {
    Options o = options();
    o.faults.seed = seed;
    o.faults.bad_wheel_counter = 0.3;  // high, so that neighbours are drawn too (they must not be damaged)
    o.faults.bad_wheel_checksum = 0.1;
    FaultCounts c;
    const std::vector<Packet> pk = plan(o, &c);
    const WheelDecoderStats st = decodeWheels(dir_ / "liwo_wheel.dbc", pk);
    EXPECT_GT(c.wheel_bad_counter, 3u) << seed;
    EXPECT_EQ(static_cast<uint64_t>(st.counter_repeats), c.wheel_bad_counter) << seed;
    EXPECT_EQ(static_cast<uint64_t>(st.checksum_errors), c.wheel_bad_checksum) << seed;
    EXPECT_EQ(st.absurd_jumps, 0) << seed;
    // Each rejected frame between two accepted ones leaves one hole in the accepted frames' counter sequence.
    const std::vector<Packet> clean = plan(options());
    std::vector<bool> damaged;
    for (size_t i = 0; i < pk.size(); ++i)
      if (pk[i].stream == Stream::Wheel) damaged.push_back(pk[i].frame.data != clean[i].frame.data);
    ASSERT_EQ(damaged.size(), 50u);
    const auto first = std::find(damaged.begin(), damaged.end(), false);
    const auto last = std::find(damaged.rbegin(), damaged.rend(), false).base();
    EXPECT_EQ(std::count(damaged.begin(), damaged.end(), true),
              static_cast<long>(c.wheel_bad_counter + c.wheel_bad_checksum));
    EXPECT_EQ(st.lost_frames, std::count(first, last, true)) << seed;
    EXPECT_EQ(st.samples + st.counter_repeats + st.checksum_errors + 1, 50) << seed;  // +1: the first frame
  }
  Options o = options();
  o.faults.bad_wheel_counter = 1.5;
  EXPECT_THROW(plan(o), std::invalid_argument);
}

TEST_F(ReplayRecording, WheelCounterWrapRollsTheCountersOverWithoutADecoderError) {
  std::vector<WheelSample> clean_samples, wrapped_samples;
  decodeWheels(dir_ / "liwo_wheel.dbc", plan(options()), &clean_samples);
  Options o = options();
  o.faults.wheel_counter_wrap_s = 0.5;
  FaultCounts c;
  const std::vector<Packet> pk = plan(o, &c);
  const WheelDecoderStats st = decodeWheels(dir_ / "liwo_wheel.dbc", pk, &wrapped_samples);
  EXPECT_EQ(c.wheel_counter_wrapped, 1u);  // both pulse counters roll over on the frame after 0.5 s
  // The frame at 0.5 s carries the counters' maximum, the next one small values.
  const DbcDatabase db = loadDbc(dir_ / "liwo_wheel.dbc");
  const DbcMessage& msg = *db.message("WHEEL_PULSES");
  std::vector<const Packet*> wheel;
  for (const Packet& q : pk)
    if (q.stream == Stream::Wheel) wheel.push_back(&q);
  ASSERT_EQ(wheel.size(), 50u);
  EXPECT_EQ(dbcExtractRaw(*msg.signal("PULSE_RL"), wheel[25]->frame), 65535);
  EXPECT_EQ(dbcExtractRaw(*msg.signal("PULSE_RR"), wheel[25]->frame), 65535);
  EXPECT_EQ(dbcExtractRaw(*msg.signal("COUNTER"), wheel[25]->frame), 15);
  EXPECT_EQ(dbcExtractRaw(*msg.signal("PULSE_RL"), wheel[26]->frame), 9);
  EXPECT_EQ(dbcExtractRaw(*msg.signal("COUNTER"), wheel[26]->frame), 0);
  // Nothing for the decoder to object to, and the same speeds as without the shift.
  EXPECT_EQ(st.checksum_errors + st.counter_gaps + st.counter_repeats + st.absurd_jumps, 0);
  ASSERT_EQ(wrapped_samples.size(), clean_samples.size());
  for (size_t i = 0; i < clean_samples.size(); ++i) {
    EXPECT_DOUBLE_EQ(wrapped_samples[i].left_mps, clean_samples[i].left_mps) << i;
    EXPECT_DOUBLE_EQ(wrapped_samples[i].right_mps, clean_samples[i].right_mps) << i;
  }
  Options late = options();
  late.faults.wheel_counter_wrap_s = 5.0;  // after the last frame
  EXPECT_THROW(plan(late), std::invalid_argument);
}

}  // namespace
}  // namespace liwo::replay
