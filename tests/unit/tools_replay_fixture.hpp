#pragma once
// The test recording of liwo-replay's unit tests (tools_replay_test.cpp, tools_replay_faults_test.cpp), written
// by the fixture itself into a temporary folder.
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

namespace liwo::replay::replay_test {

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

  inline static fs::path dir_;
};

}  // namespace liwo::replay::replay_test
