#pragma once
// The sensor receivers of liwod: one object per sensor, each driving its socket from the drivers library and
// filling its pipeline inlet. Constructors open the sockets (so a wrong port or a missing CAN interface fails
// at start, before READY=1); run() is the thread body and returns within ~100 ms of a stop request.
//
// Time: every sample leaves a receiver on one clock, the estimator's. When the mode uses the IMU that is the
// IMU's own sensor clock: the IMU receiver measures how the host's CLOCK_REALTIME maps onto it (SensorClock) and
// the LiDAR and CAN receivers, whose stamps are host receive times (CAN) or microseconds past the hour resolved
// against host time (Velodyne), convert through it. In lidar mode the clock is CLOCK_REALTIME. The configured
// sensors.<name>.time_offset_ns is added on top.
#include <array>
#include <atomic>
#include <climits>
#include <cstdint>
#include <liwo/daemon/config.hpp>
#include <liwo/daemon/pipeline.hpp>
#include <memory>
#include <stop_token>

namespace liwo::daemon {

// host CLOCK_REALTIME -> estimator clock. Written by the IMU receiver thread, read by the others (lock-free).
// The estimator clock is the IMU's clock as first seen, kept continuous: a later step of the IMU's clock (a
// GPS/PTP re-sync, a sensor reset, a fault: |change| > 1 s against the host) is absorbed into a correction of the
// IMU's stamps, so the estimator neither integrates across it nor refuses every later sample; a step of the host's
// CLOCK_REALTIME (NTP) is told apart with CLOCK_MONOTONIC and only re-anchors the offset. Both are counted.
// The map is sensor = host + offset + skew * (host - ref): skew is 0 unless the IMU's clock runs more than 1 %
// fast or slow against the host's, which only a replay at a rate other than 1 with the recorded sensor times
// does (liwo-replay --rate 0.5: the IMU's clock advances 0.5 s per host second, skew -0.5). Then the CAN frames'
// host receive stamps and the Velodyne hour resolution follow the replayed sensor time, not the wall clock.
class SensorClock {
 public:
  // The IMU receiver reports each sample: sensor time, kernel receive time (CLOCK_REALTIME) of its datagram and
  // CLOCK_MONOTONIC at about that time (INT64_MIN: unknown, the host clock is taken as steady). Returns the
  // sample's time on the estimator clock. The offset follows the smallest transport delay seen over a sliding
  // window, so queueing jitter does not move it.
  int64_t observe(int64_t sensor_t_ns, int64_t host_rx_ns, int64_t host_mono_ns = INT64_MIN);
  bool known() const { return known_.load(std::memory_order_acquire); }
  // host time on the estimator clock; identity while unknown (or in lidar mode, where nobody observes).
  int64_t toSensor(int64_t host_ns) const;
  // sensor - host at the last sample's host time (the minimum-delay estimate).
  int64_t offsetNs() const { return read().offset_ns; }
  // Sensor seconds per host second: 1 exactly unless the clocks' rates differ by more than 1 %.
  double rate() const { return 1.0 + read().skew; }
  // Steps of the IMU's own clock absorbed so far, and the correction now added to its stamps.
  uint64_t jumps() const { return jumps_.load(std::memory_order_relaxed); }
  int64_t correctionNs() const { return correction_ns_; }  // IMU thread only
  // Steps of the host's CLOCK_REALTIME (the offset re-anchored; host stamps must be resolved afresh).
  uint64_t reanchors() const { return reanchors_.load(std::memory_order_relaxed); }

 private:
  // The window is kBuckets buckets of kBucketNs host time: the oldest leaves as a new one opens, so the minimum
  // spans the last (kBuckets - 1) .. kBuckets bucket lengths (1.5 .. 2 s) without storing every sample.
  static constexpr int kBuckets = 4;
  static constexpr int64_t kBucketNs = 500'000'000;
  static constexpr int64_t kJumpNs = 1'000'000'000;
  // The skew is measured between the best samples of the oldest and the newest bucket, once they are this far
  // apart; below kMinSkew it is taken as 0 (crystals differ by < 100 ppm; a 1 % skew from jitter would need
  // minimum delays that differ by 5 ms over 0.5 s).
  static constexpr int64_t kSkewBaselineNs = 250'000'000;
  static constexpr double kMinSkew = 0.01;
  struct Map {
    int64_t ref_ns = 0;     // host time the offset is given at
    int64_t offset_ns = 0;  // sensor - host at ref_ns
    double skew = 0.0;      // d(sensor - host) / d(host)
  };
  // The map goes out through a ring of kSlots copies and a generation counter: the IMU thread fills the next
  // slot, then bumps the generation; a reader copies the current slot and retries only if the writer lapped it
  // meanwhile. Unlike a seqlock, a reader never waits for a writer in mid-write, which under SCHED_FIFO on one
  // CPU (a higher-priority receiver preempting the IMU thread) would spin forever.
  static constexpr uint64_t kSlots = 4;
  friend struct SensorClockTestAccess;  // tests: a writer stopped in mid-publish
  Map read() const;
  void publish(const Map& m);
  void reanchor(int64_t diff_ns, int64_t host_rx_ns);
  // sensor - host of the window's best sample, carried to host time h with the current skew.
  int64_t bestDiffAt(int64_t h) const;

  struct Slot {
    std::atomic<int64_t> ref_ns{0};
    std::atomic<int64_t> offset_ns{0};
    std::atomic<double> skew{0.0};
  };
  std::array<Slot, kSlots> slots_{};
  std::atomic<uint64_t> generation_{0};  // slots_[generation_ % kSlots] is the current map
  std::atomic<bool> known_{false};
  std::atomic<uint64_t> jumps_{0};
  std::atomic<uint64_t> reanchors_{0};
  int64_t correction_ns_ = 0;       // added to the IMU's stamps (sum of its absorbed steps)
  int64_t real_minus_mono_ns_ = 0;  // host CLOCK_REALTIME - CLOCK_MONOTONIC at the last sample
  bool have_mono_ = false;
  double skew_now_ = 0.0;  // the IMU thread's current skew estimate (readers get it through slots_)
  // IMU-thread-only window state: per bucket the sample with the largest sensor - host difference (= the
  // smallest delay), as its host time and difference.
  std::array<int64_t, kBuckets> best_host_ns_{};
  std::array<int64_t, kBuckets> best_ns_{};
  std::array<int64_t, kBuckets> first_host_ns_{};  // host time of the bucket's first sample
  std::array<bool, kBuckets> used_{};
  int current_ = 0;
  int64_t bucket_start_ns_ = 0;
};

// Velodyne data packets on UDP -> PacketDecoder -> SweepAssembler -> SweepInlet (sweep copied into the
// preallocated slot; first/last packet stamps on CLOCK_MONOTONIC for the latency report).
class LidarReceiver {
 public:
  // Throws std::runtime_error naming the config key and the address on a socket failure.
  LidarReceiver(const Config& cfg, const SensorClock& clock);
  ~LidarReceiver();
  void run(std::stop_token st, SweepInlet& inlet);
  uint16_t port() const;  // the bound UDP port

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// IMU datagrams v1 on UDP -> ImuStream (CRC, gaps, duplicates, reorders counted) -> SampleInlet.
class ImuReceiver {
 public:
  ImuReceiver(const Config& cfg, SensorClock& clock);
  ~ImuReceiver();
  void run(std::stop_token st, SampleInlet<ImuSample>& inlet);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// SocketCAN frames -> WheelDecoder (DBC) -> SampleInlet. Survives the interface going down and up (bus-off,
// ip link down) by reconnecting; error frames are counted and logged (rate-limited).
class WheelReceiver {
 public:
  // Throws std::runtime_error naming sensors.can.iface (no such interface, kernel without CAN) or the DBC.
  WheelReceiver(const Config& cfg, const SensorClock& clock);
  ~WheelReceiver();
  void run(std::stop_token st, SampleInlet<WheelSample>& inlet);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace liwo::daemon
