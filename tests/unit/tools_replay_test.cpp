// liwo-replay's engine: the schedule merge, deadlines and rate scaling, sensor-time rewriting checked with the
// drivers' own decoders, loops, --only, every fault kind (counted exactly, and seen by the receivers'
// decoders), the jitter statistics and the printed liwod config. Recordings are written by the test itself.
#include <gtest/gtest.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <liwo/core/noise.hpp>
#include <map>
#include <string>
#include <vector>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/dbc.hpp"
#include "liwo/drivers/imu_datagram.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"
#include "liwo/drivers/wheel_decoder.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/replay.hpp"
#include "liwo/tools/replay_config.hpp"

namespace liwo::replay {
namespace {

constexpr int64_t kHourStartNs = 1'699'999'200'000'000'000;  // a whole hour
constexpr int64_t kT0 = kHourStartNs + 100'000'000;          // first event of the test recording
constexpr int64_t kLidarStepNs = 1'327'104;                  // VLP-16 single return packet period
constexpr int kImuFirstSeq = 100;

namespace fs = std::filesystem;

// A one-second recording: VLP-16 data packets, one position packet, 200 Hz IMU, 50 Hz wheel frames (one of
// them at exactly an IMU datagram's time).
class ReplayRecording : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("liwo_replay_unit_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    fs::copy_file(fs::path(LIWO_SOURCE_DIR) / "config/dbc/liwo_wheel.dbc", dir_ / "liwo_wheel.dbc",
                  fs::copy_options::overwrite_existing);
    RecordingManifest m;
    m.wheel.dbc = "liwo_wheel.dbc";
    m.wheel.message = "WHEEL_PULSES";
    m.wheel.signal_left = "PULSE_RL";
    m.wheel.signal_right = "PULSE_RR";
    m.wheel.signal_counter = "COUNTER";
    m.wheel.signal_checksum = "CHECKSUM";
    m.wheel.checksum_kind = "liwo_sum8";
    m.wheel.ticks_per_rev = 96;
    m.wheel.diameter_left_m = m.wheel.diameter_right_m = 0.65;
    m.wheel.track_width_m = 1.6;
    m.imu.acc_noise_density = 0.002;
    m.imu.gyro_noise_density = 0.00017;
    m.imu.acc_bias_random_walk = 0.0003;
    m.imu.gyro_bias_random_walk = 2e-5;
    m.ground_truth = "";
    saveManifest(dir_ / "manifest.yaml", m);

    struct Item {
      int64_t t;
      uint16_t port;
      std::vector<uint8_t> bytes;
    };
    std::vector<Item> items;
    velodyne::PacketEncoder enc(velodyne::Model::VLP16);
    std::array<uint8_t, 1206> packet{};
    double az = 0.0;
    for (int64_t t = kT0; t < kT0 + 1'000'000'000; t += kLidarStepNs) {
      const auto us = static_cast<uint32_t>(((t - kHourStartNs) / 1000) % 3'600'000'000LL);
      for (int s = 0; s < 24; ++s) {
        velodyne::FiringSequence seq;
        seq.azimuth_deg = az;
        az = std::fmod(az + 0.2, 360.0);
        for (int l = 0; l < 16; ++l) seq.range_m[static_cast<size_t>(l)] = 5.0f + 0.1f * static_cast<float>(l);
        if (enc.add(seq, us, packet)) items.push_back({t + 1'300'000, 2368, {packet.begin(), packet.end()}});
      }
    }
    const auto pos =
        velodyne::encodePositionPacket(500'000, "$GPRMC,220000,A,4807.038,N,01131.000,E,0,0,141123,,*1A");
    items.push_back({kT0 + 500'000'000, 8308, {pos.begin(), pos.end()}});
    for (int i = 0; i < 200; ++i) {
      ImuDatagram d;
      d.seq = static_cast<uint32_t>(kImuFirstSeq + i);
      d.t_ns = kT0 + i * 5'000'000;
      d.gyro_radps = {0.01f, -0.02f, 0.03f};
      d.acc_mps2 = {0.1f, -0.2f, 9.81f};
      items.push_back({d.t_ns + 200'000, 7000, encodeImuDatagram(d)});
    }
    std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) { return a.t < b.t; });
    pcap::PcapWriter w;
    ASSERT_TRUE(w.open((dir_ / "lidar_imu.pcap").string()));
    for (const Item& it : items) w.write(it.t, {0xC0A80132, 9000}, {0xC0A80164, it.port}, it.bytes);
    w.close();

    const DbcDatabase db = loadDbc(dir_ / "liwo_wheel.dbc");
    const DbcMessage* msg = db.message("WHEEL_PULSES");
    std::ofstream log(dir_ / "wheels.log");
    CandumpWriter cw(log);
    for (int i = 0; i < 50; ++i) {
      CanFrame f = dbcEmptyFrame(*msg);
      f.t_ns = kT0 + 200'000 + i * 20'000'000;  // i = 0: the same time as the first IMU datagram
      dbcInsertRaw(*msg->signal("PULSE_RL"), (60000 + 10 * i) % 65536, f);
      dbcInsertRaw(*msg->signal("PULSE_RR"), (60000 + 11 * i) % 65536, f);
      dbcInsertRaw(*msg->signal("COUNTER"), i % 16, f);
      fillLiwoSum8(*msg->signal("CHECKSUM"), f);
      cw.write(f, "vcan0");
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static Options options() {
    Options o;
    o.recording = dir_;
    return o;
  }
  static std::vector<Packet> plan(const Options& o, FaultCounts* counts = nullptr) {
    const RecordingManifest m = loadManifest(dir_ / "manifest.yaml");
    Planner p(o, m, dir_ / "manifest.yaml");
    std::vector<Packet> out;
    Packet pk;
    while (p.next(pk)) out.push_back(pk);
    if (counts != nullptr) *counts = p.faults();
    return out;
  }
  static std::vector<Event> events() {
    Schedule s(loadManifest(dir_ / "manifest.yaml"), dir_ / "manifest.yaml");
    std::vector<Event> out;
    Event e;
    while (s.next(e)) out.push_back(e);
    return out;
  }
  static std::vector<Packet> of(const std::vector<Packet>& v, Stream s) {
    std::vector<Packet> out;
    for (const Packet& p : v)
      if (p.stream == s) out.push_back(p);
    return out;
  }

  static fs::path dir_;
};
fs::path ReplayRecording::dir_;

TEST_F(ReplayRecording, ScheduleMergesBothFilesInTimeOrder) {
  const auto ev = events();
  std::map<Stream, int> n;
  for (size_t i = 0; i < ev.size(); ++i) {
    ++n[ev[i].stream];
    if (i > 0) {
      ASSERT_LE(ev[i - 1].t_ns, ev[i].t_ns) << "event " << i;
    }
  }
  EXPECT_EQ(n[Stream::Imu], 200);
  EXPECT_EQ(n[Stream::Wheel], 50);
  EXPECT_EQ(n[Stream::LidarPosition], 1);
  EXPECT_EQ(n[Stream::Lidar], static_cast<int>(std::ceil(1e9 / kLidarStepNs)));
  EXPECT_EQ(n[Stream::Other], 0);
  // A datagram and a frame at the same time: the datagram first.
  const auto first_imu =
      std::find_if(ev.begin(), ev.end(), [](const Event& e) { return e.stream == Stream::Imu; });
  ASSERT_NE(first_imu, ev.end());
  ASSERT_NE(first_imu + 1, ev.end());
  EXPECT_EQ((first_imu + 1)->stream, Stream::Wheel);
  EXPECT_EQ((first_imu + 1)->t_ns, first_imu->t_ns);
  const ScheduleSummary s = summarise(loadManifest(dir_), dir_ / "manifest.yaml");
  EXPECT_EQ(s.first_ns, ev.front().t_ns);
  EXPECT_EQ(s.last_ns, ev.back().t_ns);
  EXPECT_EQ(s.imu_first_seq, kImuFirstSeq);
  EXPECT_EQ(s.imu_last_seq, kImuFirstSeq + 199);
}

TEST_F(ReplayRecording, RateOneSendsEverythingUntouchedAtRecordedOffsets) {
  const auto ev = events();
  const auto pk = plan(options());
  ASSERT_EQ(pk.size(), ev.size());
  for (size_t i = 0; i < ev.size(); ++i) {
    ASSERT_EQ(pk[i].stream, ev[i].stream);
    EXPECT_EQ(pk[i].deadline_ns, ev[i].t_ns - ev.front().t_ns);
    if (ev[i].stream == Stream::Wheel) {
      EXPECT_EQ(pk[i].frame.id, ev[i].frame.id);
      EXPECT_EQ(pk[i].frame.data, ev[i].frame.data);
    } else {
      EXPECT_EQ(pk[i].bytes, ev[i].bytes) << "packet " << i << " changed at rate 1";
      EXPECT_EQ(pk[i].port, ev[i].port);
    }
  }
}

TEST_F(ReplayRecording, RateScalesDeadlinesAndRewritesSensorTimesConsistently) {
  const auto ev = events();
  const int64_t begin = ev.front().t_ns;
  for (const double rate : {2.0, 0.5}) {
    Options o = options();
    o.rate = rate;
    const auto pk = plan(o);
    ASSERT_EQ(pk.size(), ev.size());
    velodyne::PacketDecoder dec_orig, dec_new;
    ImuStream imu;
    for (size_t i = 0; i < ev.size(); ++i) {
      const double expect_deadline = static_cast<double>(ev[i].t_ns - begin) / rate;
      EXPECT_NEAR(static_cast<double>(pk[i].deadline_ns), expect_deadline, 1.0);
      const auto scaled = [&](int64_t t) {  // exact integer arithmetic: doubles lose ns at epoch magnitudes
        return begin + static_cast<int64_t>(std::llround(static_cast<double>(t - begin) / rate));
      };
      if (ev[i].stream == Stream::Imu) {
        const auto before = decodeImuDatagram(ev[i].bytes);
        ImuDecodeError err{};
        const auto after = decodeImuDatagram(pk[i].bytes, &err);
        ASSERT_TRUE(after.has_value()) << "rewritten IMU datagram does not decode: " << toString(err);
        EXPECT_EQ(after->seq, before->seq);
        EXPECT_LE(std::abs(after->t_ns - scaled(before->t_ns)), 1);
        EXPECT_EQ(after->acc_mps2, before->acc_mps2);
        EXPECT_TRUE(imu.push(pk[i].bytes).has_value());
      } else if (ev[i].stream == Stream::Lidar) {
        std::vector<Point> pts;
        // The decoders resolve the hour against the (scaled) host time, as liwod does.
        const auto a = dec_orig.decode(ev[i].bytes, ev[i].t_ns, pts);
        const auto b = dec_new.decode(pk[i].bytes, scaled(ev[i].t_ns), pts);
        ASSERT_TRUE(a && b);
        EXPECT_LE(std::abs(b->t_first_ns - scaled(a->t_first_ns)), 1000);  // us resolution
        EXPECT_EQ(std::vector<uint8_t>(pk[i].bytes.begin(), pk[i].bytes.begin() + 1200),
                  std::vector<uint8_t>(ev[i].bytes.begin(), ev[i].bytes.begin() + 1200));
      } else if (ev[i].stream == Stream::LidarPosition) {
        EXPECT_EQ(pk[i].bytes, ev[i].bytes) << "position packets are left alone";
      }
    }
    EXPECT_EQ(imu.stats().accepted, 200u);
    // --keep-sensor-time: only the deadlines scale.
    o.keep_sensor_time = true;
    const auto kept = plan(o);
    for (size_t i = 0; i < ev.size(); ++i)
      if (ev[i].stream != Stream::Wheel) {
        EXPECT_EQ(kept[i].bytes, ev[i].bytes);
      }
  }
}

TEST(ReplayTime, PastHourArithmeticWrapsAtTheHour) {
  EXPECT_EQ(pastHourUs(kHourStartNs + 1'234'567'000), 1'234'567u);
  EXPECT_EQ(pastHourUs(kHourStartNs - 1000), 3'599'999'999u);
  EXPECT_EQ(resolvePastHour(3'599'999'000u, kHourStartNs + 5'000'000), kHourStartNs - 1'000'000);
  EXPECT_EQ(resolvePastHour(1000u, kHourStartNs - 5'000'000), kHourStartNs + 1'000'000);
  EXPECT_EQ(resolvePastHour(1'800'000'000u, kHourStartNs), kHourStartNs + 1'800'000'000'000);
  // A rewrite that crosses the hour writes the new hour's microseconds.
  std::vector<uint8_t> pkt(kVelodyneDataBytes, 0);
  pkt[0] = 0xFF;
  pkt[1] = 0xEE;
  setVelodyneStampUs(pkt, 3'599'000'000u);
  TimeMap map;
  map.origin_ns = kHourStartNs - 2'000'000'000;
  map.rate = 0.5;  // 1 s after origin becomes 2 s after it: 1 s into the next hour
  EXPECT_TRUE(rewriteVelodyneStamp(pkt, kHourStartNs - 1'000'000'000, map));
  EXPECT_EQ(velodyneStampUs(pkt), 0u);
  std::vector<uint8_t> not_velodyne(100, 0);
  EXPECT_FALSE(rewriteVelodyneStamp(not_velodyne, kHourStartNs, map));
}

TEST_F(ReplayRecording, LoopsShiftSensorTimesAndSequenceNumbersSoTheyKeepIncreasing) {
  Options o = options();
  o.loop = true;
  parseOnly("imu,wheel", o);
  const RecordingManifest m = loadManifest(dir_);
  Planner p(o, m, dir_ / "manifest.yaml");
  ImuStream imu;
  std::vector<Packet> pk;
  Packet x;
  while (p.loopsStarted() <= 3 && p.next(x)) pk.push_back(x);
  pk.pop_back();  // the first packet of the 4th loop
  int64_t last_deadline = -1;
  int imu_count = 0;
  for (const Packet& q : pk) {
    EXPECT_GE(q.deadline_ns, last_deadline);
    last_deadline = q.deadline_ns;
    if (q.stream != Stream::Imu) continue;
    ++imu_count;
    EXPECT_TRUE(imu.push(q.bytes).has_value()) << "IMU datagram " << imu_count << " rejected across the loop";
  }
  EXPECT_EQ(imu_count, 3 * 200);
  EXPECT_EQ(imu.stats().accepted, 600u);
  EXPECT_EQ(imu.stats().restarts + imu.stats().gaps + imu.stats().time_backwards, 0u);
  // Period: the window (first to last event) plus one IMU step; loop 2 starts exactly 2 periods in.
  const Window& w = p.window();
  EXPECT_EQ(w.imu_seq_period, 200u);
  EXPECT_EQ(w.period_ns, w.summary.last_ns - w.begin_ns + 5'000'000);
  EXPECT_EQ(imu.last()->seq, static_cast<uint32_t>(kImuFirstSeq + 599));
  EXPECT_EQ(imu.last()->t_ns, kT0 + 199 * 5'000'000 + 2 * w.period_ns);
}

TEST_F(ReplayRecording, StartAndDurationSelectAWindowAndOnlySelectsStreams) {
  Options o = options();
  o.start_s = 0.25;
  o.duration_s = 0.5;
  parseOnly("lidar", o);
  const auto pk = plan(o);
  const auto ev = events();
  const int64_t from = ev.front().t_ns + 250'000'000, to = from + 500'000'000;
  size_t expect = 0;
  for (const Event& e : ev)
    if (e.t_ns >= from && e.t_ns < to && (e.stream == Stream::Lidar || e.stream == Stream::LidarPosition))
      ++expect;
  ASSERT_EQ(pk.size(), expect);
  EXPECT_EQ(of(pk, Stream::LidarPosition).size(), 1u);
  for (const Packet& q : pk) {
    EXPECT_TRUE(q.stream == Stream::Lidar || q.stream == Stream::LidarPosition);
    EXPECT_GE(q.deadline_ns, 0);
    EXPECT_LT(q.deadline_ns, 500'000'000);
  }
  EXPECT_THROW(parseOnly("lidar,gps", o), std::invalid_argument);
  EXPECT_THROW(parseOnly(",", o), std::invalid_argument);
  Options late = options();
  late.start_s = 5.0;  // past the end
  EXPECT_THROW(plan(late), std::runtime_error);
  Options bad = options();
  bad.rate = 20.0;
  EXPECT_THROW(plan(bad), std::invalid_argument);
}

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

TEST(ReplayJitter, PercentilesOfTheHistogram) {
  JitterStats j;
  EXPECT_EQ(j.percentileUs(0.5), 0.0);
  for (int i = 1; i <= 1000; ++i) j.add(i * 1000);  // 1 .. 1000 us
  j.add(50'000'000);                                // one 50 ms outlier, beyond the bins
  EXPECT_EQ(j.count(), 1001u);
  EXPECT_NEAR(j.percentileUs(0.5), 501.0, 0.2);
  EXPECT_NEAR(j.percentileUs(0.99), 991.0, 0.2);
  EXPECT_DOUBLE_EQ(j.maxUs(), 50'000.0);
  EXPECT_DOUBLE_EQ(j.percentileUs(1.0), 50'000.0);
  j.add(-5000);
  EXPECT_EQ(j.early(), 1u);
  EXPECT_DOUBLE_EQ(j.minUs(), -5.0);
}

TEST_F(ReplayRecording, RunSendsEveryPacketInOrderAndReports) {
  Options o = options();
  o.rate = 10.0;  // 0.1 s of wall time
  const RecordingManifest m = loadManifest(dir_);
  Planner p(o, m, dir_ / "manifest.yaml");
  std::vector<std::vector<uint8_t>> udp;
  std::vector<CanFrame> can;
  Transport t;
  t.udp = [&](uint16_t, std::span<const uint8_t> b) {
    udp.emplace_back(b.begin(), b.end());
    return udp.size() % 100 != 0;  // every 100th "fails"
  };
  t.can = [&](const CanFrame& f) {
    can.push_back(f);
    return true;
  };
  std::atomic<bool> stop{false};
  const Report r = run(p, t, o, &stop);
  const auto ev = events();
  EXPECT_EQ(udp.size() + can.size(), ev.size());
  EXPECT_EQ(can.size(), 50u);
  EXPECT_EQ(r.jitter.count(), ev.size());
  uint64_t sent = 0, errors = 0;
  for (const auto& c : r.streams) sent += c.sent, errors += c.send_errors;
  EXPECT_EQ(errors, udp.size() / 100);
  EXPECT_EQ(sent + errors, ev.size());
  EXPECT_EQ(
      r.streams[static_cast<size_t>(Stream::Imu)].sent + r.streams[static_cast<size_t>(Stream::Imu)].send_errors,
      200u);
  EXPECT_GT(r.wall_s, 0.09);
  EXPECT_EQ(r.jitter.early(), 0u);
  const std::string text = formatReport(r);
  EXPECT_NE(text.find("p99"), std::string::npos);
  const YAML::Node js = YAML::Load(reportJson(r));  // JSON is YAML
  EXPECT_EQ(js["streams"]["wheel"]["sent"].as<int>(), 50);
  EXPECT_EQ(js["jitter_us"]["count"].as<size_t>(), ev.size());
  // A stop request ends the run at once.
  Planner p2(o, m, dir_ / "manifest.yaml");
  stop = true;
  const Report r2 = run(p2, t, o, &stop);
  EXPECT_TRUE(r2.interrupted);
  EXPECT_EQ(r2.jitter.count(), 0u);
}

TEST_F(ReplayRecording, PrintedConfigDescribesTheRecording) {
  const RecordingManifest m = loadManifest(dir_);
  PrintConfigOptions pc;
  const YAML::Node y = YAML::Load(liwodConfigYaml(m, dir_ / "manifest.yaml", pc));
  EXPECT_EQ(y["mode"].as<std::string>(), "liwo");
  EXPECT_EQ(y["sensors"]["lidar"]["model"].as<std::string>(), "VLP-16");
  EXPECT_EQ(y["sensors"]["lidar"]["port"].as<int>(), 2368);
  EXPECT_EQ(y["sensors"]["lidar"]["bind_address"].as<std::string>(), "127.0.0.1");
  EXPECT_EQ(y["sensors"]["lidar"]["allowed_source"].as<std::string>(), "127.0.0.1");
  EXPECT_EQ(y["sensors"]["imu"]["port"].as<int>(), 7000);
  EXPECT_EQ(y["sensors"]["can"]["iface"].as<std::string>(), "vcan0");
  EXPECT_EQ(fs::path(y["sensors"]["can"]["dbc"].as<std::string>()), fs::absolute(dir_ / "liwo_wheel.dbc"));
  const YAML::Node w = y["sensors"]["can"]["wheel"];
  EXPECT_EQ(w["kind"].as<std::string>(), "pulse");
  EXPECT_EQ(w["left"]["signal"].as<std::string>(), "PULSE_RL");
  EXPECT_EQ(w["right"]["message"].as<std::string>(), "WHEEL_PULSES");
  EXPECT_EQ(w["counter"].as<std::string>(), "COUNTER");
  EXPECT_EQ(w["checksum"].as<std::string>(), "CHECKSUM");
  EXPECT_EQ(w["checksum_kind"].as<std::string>(), "liwo_sum8");
  EXPECT_EQ(w["ticks_per_rev"].as<int>(), 96);
  EXPECT_DOUBLE_EQ(w["track_width_m"].as<double>(), 1.6);
  EXPECT_EQ(y["sync"]["max_wait_ms"].as<int>(), 30);
  EXPECT_EQ(y["extrinsics"]["T_imu_lidar"]["quat_xyzw"].size(), 4u);
  // The estimator's tuned noise (as liwo-run), not the recording's densities (0.002 here).
  EXPECT_DOUBLE_EQ(y["noise"]["acc_noise_density"].as<double>(), liwo::ImuWheelNoise{}.acc_noise_density);
  EXPECT_DOUBLE_EQ(y["noise"]["gyro_bias_random_walk"].as<double>(), liwo::ImuWheelNoise{}.gyro_bias_rw);
  pc.wheel = false;
  pc.can_iface = "can1";
  const YAML::Node lio = YAML::Load(liwodConfigYaml(m, dir_ / "manifest.yaml", pc));
  EXPECT_EQ(lio["mode"].as<std::string>(), "lio");
  EXPECT_FALSE(lio["sensors"]["can"].IsDefined());
  EXPECT_FALSE(lio["extrinsics"]["T_imu_wheel"].IsDefined());
  EXPECT_EQ(sourceAddressFor("127.0.0.1"), "127.0.0.1");
  EXPECT_EQ(sourceAddressFor("not-an-address"), "");
}

}  // namespace
}  // namespace liwo::replay
