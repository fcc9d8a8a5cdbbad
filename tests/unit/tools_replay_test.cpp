// liwo-replay's engine: the schedule merge, deadlines and rate scaling, sensor-time rewriting checked with the
// drivers' own decoders, loops, --only, the jitter statistics, run() with a fake transport and the printed liwod
// config. The faults: tools_replay_faults_test.cpp. The recording is written by the fixture
// (tools_replay_fixture.hpp).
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
  // Without wheels liwod still publishes the recording's vehicle frame (its ground truth's), not the IMU.
  ASSERT_TRUE(lio["extrinsics"]["T_imu_vehicle"].IsDefined());
  EXPECT_NEAR(lio["extrinsics"]["T_imu_vehicle"]["xyz"][2].as<double>(), m.wheel.T_imu_wheel.translation().z(), 1e-9);
  RecordingManifest mv = m;
  mv.T_imu_vehicle = Eigen::Isometry3d(Eigen::Translation3d(0.1, 0.0, -1.5));
  const YAML::Node lv = YAML::Load(liwodConfigYaml(mv, dir_ / "manifest.yaml", pc));
  EXPECT_NEAR(lv["extrinsics"]["T_imu_vehicle"]["xyz"][2].as<double>(), -1.5, 1e-9);
  EXPECT_EQ(sourceAddressFor("127.0.0.1"), "127.0.0.1");
  EXPECT_EQ(sourceAddressFor("not-an-address"), "");
}

}  // namespace
}  // namespace liwo::replay
