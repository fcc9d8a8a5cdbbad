// The LiDAR and IMU receivers on their own threads with a slow sweep consumer and other threads reading the
// estimator clock, fed over loopback by synthetic VLP-16 packets and IMU datagrams (run under TSan in CI): no
// race, every sweep either consumed or counted as dropped, IMU samples in order.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <liwo/daemon/receivers.hpp>
#include <liwo/daemon/threads.hpp>
#include <liwo/drivers/imu_datagram.hpp>
#include <liwo/drivers/udp_receiver.hpp>
#include <liwo/drivers/velodyne_encoder.hpp>
#include <thread>
#include <vector>

namespace liwo::daemon {
namespace {

using namespace std::chrono_literals;

TEST(DaemonReceiversConcurrency, SlowConsumerAndClockReaders) {
  const auto base = static_cast<uint16_t>(40000 + ::getpid() % 10000 + 7);
  Config cfg;
  cfg.mode = Mode::kLio;
  cfg.lidar.bind_address = cfg.imu.bind_address = "127.0.0.1";
  cfg.lidar.port = base;
  cfg.imu.port = static_cast<uint16_t>(base + 1);
  cfg.imu.enabled = true;

  Counters counters;
  SweepChannel channel(2, 1, 60000, counters.sweeps_dropped);  // tiny: the slow consumer forces drops
  SampleQueue<ImuSample> imu_q(1 << 14);
  SweepInlet lidar_inlet(channel, counters);
  SampleInlet<ImuSample> imu_inlet(imu_q, counters.imu_received, counters.imu_overflows, counters.imu_rejected,
                                   "IMU");
  SensorClock clock;
  LidarReceiver lidar(cfg, clock);
  ImuReceiver imu(cfg, clock);

  std::atomic<uint64_t> consumed{0};
  std::atomic<int64_t> clock_reads{0};
  std::vector<ImuSample> imu_out;
  {
    std::vector<std::jthread> threads;
    threads.emplace_back([&](std::stop_token st) { lidar.run(st, lidar_inlet); });
    threads.emplace_back([&](std::stop_token st) { imu.run(st, imu_inlet); });
    threads.emplace_back([&](std::stop_token st) {
      while (!st.stop_requested()) {
        SweepSlot* s = channel.take(5ms);
        if (s == nullptr) continue;
        EXPECT_FALSE(s->sweep.points.empty());
        std::this_thread::sleep_for(15ms);  // slower than the 10 Hz rotation in bursts
        channel.recycle(s);
        consumed.fetch_add(1);
      }
    });
    threads.emplace_back([&](std::stop_token st) {
      ImuSample a;
      while (!st.stop_requested())
        if (imu_q.popFor(a, 5ms)) imu_out.push_back(a);
    });
    threads.emplace_back([&](std::stop_token st) {
      while (!st.stop_requested()) {
        if (clock.known()) clock_reads.fetch_add(clock.toSensor(realtimeNs()) != 0 ? 1 : 0);
        std::this_thread::yield();
      }
    });

    UdpSender to_lidar("127.0.0.1", cfg.lidar.port);
    UdpSender to_imu("127.0.0.1", cfg.imu.port);
    velodyne::PacketEncoder enc(velodyne::Model::VLP16);
    std::array<uint8_t, 1206> packet{};
    const int64_t t0_ns = realtimeNs();
    const auto t0_us = static_cast<uint32_t>((t0_ns / 1000) % 3'600'000'000LL);
    // Sent faster than real time (the decoder only needs sensor times to advance like a rotation).
    constexpr int kSequences = 24 * 1500;  // 1500 packets, 2 s of a 10 Hz VLP-16
    uint32_t imu_seq = 0;
    for (int k = 0; k < kSequences; ++k) {
      velodyne::FiringSequence f;
      const double t_us = k * 55.296;
      f.azimuth_deg = std::fmod(t_us * 1e-6 * 3600.0, 360.0);
      f.range_m.fill(8.0f);
      f.intensity.fill(40);
      if (enc.add(f, t0_us + static_cast<uint32_t>(std::lround(t_us - 23 * 55.296)), packet)) {
        to_lidar.send(packet);
        if ((k / 24) % 2 == 0) {  // an IMU datagram every other packet
          ImuSample s;
          s.t_ns = t0_ns + static_cast<int64_t>(t_us * 1000.0);
          s.acc_mps2.z() = 9.81;
          to_imu.send(encodeImuDatagram(toImuDatagram(s, imu_seq++)));
        }
        if ((k / 24) % 20 == 0) std::this_thread::sleep_for(1ms);
      }
    }
    // Let the receivers drain, then stop everything.
    const auto until = std::chrono::steady_clock::now() + 3s;
    while (std::chrono::steady_clock::now() < until &&
           counters.lidar_packets.load() + counters.lidar_rejected.load() < to_lidar.sent())
      std::this_thread::sleep_for(5ms);
    std::this_thread::sleep_for(300ms);  // idle flush of the last sweep, consumer catches up
  }
  const CountersSnapshot c = counters.snapshot();
  EXPECT_GT(c.lidar_packets, 0u);
  EXPECT_GT(c.sweeps_received, 5u);
  EXPECT_GT(consumed.load(), 0u);
  EXPECT_LE(consumed.load(), c.sweeps_received);
  EXPECT_GE(consumed.load() + c.sweeps_dropped, c.sweeps_received);
  EXPECT_GT(clock_reads.load(), 0);
  ASSERT_FALSE(imu_out.empty());
  EXPECT_EQ(imu_out.size(), c.imu_received);
  for (size_t i = 1; i < imu_out.size(); ++i) ASSERT_GT(imu_out[i].t_ns, imu_out[i - 1].t_ns) << i;
}

}  // namespace
}  // namespace liwo::daemon
