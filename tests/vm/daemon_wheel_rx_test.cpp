// liwod's WheelReceiver on a real kernel CAN bus (vcan0): WHEEL_PULSES frames of config/dbc/liwo_wheel.dbc
// (liwo sum8 checksum, message counter) become wheel speeds on the estimator clock; frames before the IMU clock
// is known, bad checksums and repeated counters are counted and dropped; `ip link set vcan0 down/up` is
// survived. Without vcan0 it skips, or fails when LIWO_REQUIRE_VCAN=1 (tests/vm/run-in-vm.sh sets it).
#include <gtest/gtest.h>
#include <linux/can.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <liwo/daemon/receivers.hpp>
#include <liwo/daemon/threads.hpp>
#include <liwo/drivers/dbc.hpp>
#include <liwo/drivers/socketcan.hpp>
#include <liwo/drivers/wheel_decoder.hpp>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "test_data.hpp"

namespace liwo::daemon {
namespace {

using namespace std::chrono_literals;

std::string iface() {
  const char* e = std::getenv("LIWO_VCAN_IFACE");
  return e != nullptr && *e != '\0' ? e : "vcan0";
}

bool requireVcan() {
  const char* e = std::getenv("LIWO_REQUIRE_VCAN");
  return e != nullptr && std::string(e) == "1";
}

int run(const std::string& cmd) {
  return std::system((cmd + " >/dev/null 2>&1").c_str());
}

// Why vcan is unusable here, or "" when it is ready (created and brought up if we may).
std::string prepareVcan() {
  const int fd = ::socket(AF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0)
    return std::string("socket(AF_CAN) failed: ") + std::strerror(errno) + " (kernel without can/can-raw)";
  ::close(fd);
  const std::string n = iface();
  if (if_nametoindex(n.c_str()) == 0) {
    run("modprobe vcan");
    run("ip link add dev " + n + " type vcan");
  }
  if (if_nametoindex(n.c_str()) == 0)
    return n + " does not exist and could not be created (modprobe vcan; ip link add)";
  run("ip link set " + n + " up");
  return "";
}

#define LIWO_REQUIRE_VCAN_OR_SKIP()                                                                       \
  do {                                                                                                    \
    const std::string why = prepareVcan();                                                                \
    if (!why.empty()) {                                                                                   \
      if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but " << why;                                     \
      GTEST_SKIP() << "wheel receiver test skipped: " << why << " (run tests/vm/run-in-vm.sh, or vcan0)"; \
    }                                                                                                     \
  } while (0)

constexpr double kTicksPerRev = 96.0;
constexpr double kDiameterM = 0.65;
constexpr int64_t kClockOffsetNs = -3'600'000'000'000;  // the IMU clock runs an hour behind the host

Config wheelConfig() {
  Config c;
  c.mode = Mode::kLiwo;
  c.can.enabled = true;
  c.can.iface = iface();
  c.can.dbc = test::sourceDir() / "config/dbc/liwo_wheel.dbc";
  c.can.time_offset_ns = 2'000'000;
  c.can.kind = WheelKind::kPulse;
  c.can.left = {"WHEEL_PULSES", "PULSE_RL"};
  c.can.right = {"WHEEL_PULSES", "PULSE_RR"};
  c.can.counter = "COUNTER";
  c.can.checksum = "CHECKSUM";
  c.can.checksum_kind = ChecksumKind::kLiwoSum8;
  c.can.ticks_per_rev = kTicksPerRev;
  c.can.diameter_left_m = kDiameterM;
  c.can.diameter_right_m = kDiameterM;
  c.can.track_width_m = 1.6;
  return c;
}

// Builds WHEEL_PULSES frames like the ABS unit: rolling 16-bit counters, 4-bit message counter, sum8.
struct PulseSender {
  PulseSender() : db(loadDbc(test::sourceDir() / "config/dbc/liwo_wheel.dbc")), msg(*db.message("WHEEL_PULSES")) {
    SocketCanConfig c;
    c.iface = iface();
    c.reconnect_interval_ns = 50'000'000;
    can = std::make_unique<SocketCan>(c);
  }
  CanFrame next(uint32_t dl, uint32_t dr) {
    left = (left + dl) & 0xFFFF;
    right = (right + dr) & 0xFFFF;
    CanFrame f = dbcEmptyFrame(msg);
    dbcInsertRaw(*msg.signal("PULSE_RL"), left, f);
    dbcInsertRaw(*msg.signal("PULSE_RR"), right, f);
    dbcInsertRaw(*msg.signal("COUNTER"), counter, f);
    counter = (counter + 1) & 0xF;
    fillLiwoSum8(*msg.signal("CHECKSUM"), f);
    return f;
  }
  bool send(const CanFrame& f) { return can->send(f); }

  DbcDatabase db;
  DbcMessage msg;
  std::unique_ptr<SocketCan> can;
  uint32_t left = 65000, right = 65500;  // roll over during the test
  uint32_t counter = 0;
};

struct Rig {
  explicit Rig(const Config& cfg)
      : q(4096),
        inlet(q, counters.wheel_received, counters.wheel_overflows, counters.wheel_rejected, "wheel"),
        rx(cfg, clock) {
    thread = std::jthread([this](std::stop_token st) { rx.run(st, inlet); });
  }
  double stopMs() {
    const auto t0 = std::chrono::steady_clock::now();
    thread.request_stop();
    thread.join();
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  std::vector<WheelSample> drain() {
    std::vector<WheelSample> v;
    WheelSample s;
    while (q.pop(s)) v.push_back(s);
    return v;
  }
  Counters counters;
  SampleQueue<WheelSample> q;
  SampleInlet<WheelSample> inlet;
  SensorClock clock;
  WheelReceiver rx;
  std::jthread thread;
};

template <class P>
bool waitFor(P pred, std::chrono::milliseconds limit = 3000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

double ticksToMps(double ticks, double dt_s) {
  return ticks / kTicksPerRev * std::numbers::pi * kDiameterM / dt_s;
}

TEST(DaemonWheelRx, PulsesBecomeSpeedsOnTheImuClock) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  Rig rig(wheelConfig());
  PulseSender tx;
  std::this_thread::sleep_for(50ms);  // the receiver is polling

  // Before the IMU clock is known every sample is dropped, and counted.
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(tx.send(tx.next(20, 24)));
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_rejected.load() == 4; }))
      << rig.counters.wheel_rejected.load();  // the first pulse frame only starts the counters
  EXPECT_EQ(rig.counters.wheel_received.load(), 0u);

  const int64_t host0 = realtimeNs();
  rig.clock.observe(host0 + kClockOffsetNs, host0);
  ASSERT_TRUE(rig.clock.known());
  const int kFrames = 40;
  for (int i = 0; i < kFrames; ++i) {
    ASSERT_TRUE(tx.send(tx.next(20, 24)));
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_received.load() == kFrames; }));
  const int64_t host1 = realtimeNs();
  const std::vector<WheelSample> s = rig.drain();
  ASSERT_EQ(s.size(), static_cast<size_t>(kFrames));
  for (size_t i = 0; i < s.size(); ++i) {
    // Stamped on the IMU clock (+ the configured CAN offset), within the sending window.
    EXPECT_GE(s[i].t_ns, host0 + kClockOffsetNs - 100'000'000) << i;
    EXPECT_LE(s[i].t_ns, host1 + kClockOffsetNs + 2'000'000) << i;
    if (i > 0) {
      EXPECT_GT(s[i].t_ns, s[i - 1].t_ns) << i;
    }
    // 20 and 24 ticks per frame: the ratio is exact (same interval), the speed depends on the frame spacing.
    EXPECT_NEAR(s[i].right_mps / s[i].left_mps, 24.0 / 20.0, 1e-9) << i;
    EXPECT_GT(s[i].left_mps, ticksToMps(20, 0.200)) << i;  // spacing 20 ms nominal, at most 10x late
    EXPECT_LT(s[i].left_mps, ticksToMps(20, 0.015)) << i;
  }
  // On average the frames were 20 ms apart (sleep jitter, slower under emulation).
  double speed_sum = 0.0;
  for (const WheelSample& w : s) speed_sum += w.left_mps;
  EXPECT_NEAR(speed_sum / kFrames, ticksToMps(20, 0.020), ticksToMps(20, 0.020) * 0.5);
  EXPECT_EQ(rig.counters.wheel_rejected.load(), 4u);
  EXPECT_LT(rig.stopMs(), 200.0);
}

TEST(DaemonWheelRx, BadChecksumAndRepeatedCounterAreCounted) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  Rig rig(wheelConfig());
  const int64_t host0 = realtimeNs();
  rig.clock.observe(host0 + kClockOffsetNs, host0);
  PulseSender tx;
  std::this_thread::sleep_for(50ms);

  ASSERT_TRUE(tx.send(tx.next(10, 10)));  // starts the counters
  std::this_thread::sleep_for(20ms);
  ASSERT_TRUE(tx.send(tx.next(10, 10)));
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_received.load() == 1; }));
  CanFrame bad = tx.next(10, 10);
  bad.data[7] ^= 0x01;  // the checksum byte
  std::this_thread::sleep_for(20ms);
  ASSERT_TRUE(tx.send(bad));
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_rejected.load() == 1; }));
  std::this_thread::sleep_for(20ms);
  const CanFrame good = tx.next(10, 10);
  ASSERT_TRUE(tx.send(good));
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_received.load() == 2; }));
  std::this_thread::sleep_for(20ms);
  ASSERT_TRUE(tx.send(good));  // the same counter again: a repeated frame
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_rejected.load() == 2; }));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(rig.counters.wheel_received.load(), 2u);
  const std::vector<WheelSample> s = rig.drain();
  ASSERT_EQ(s.size(), 2u);
  // The sample after the dropped frame spans two frames' ticks (20 per wheel) over two intervals.
  EXPECT_NEAR(s[1].left_mps, s[1].right_mps, 1e-9);
  EXPECT_GT(s[1].left_mps, 0.0);
  EXPECT_LT(rig.stopMs(), 200.0);
}

TEST(DaemonWheelRx, SurvivesInterfaceDownAndUp) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  const std::string n = iface();
  Rig rig(wheelConfig());
  const int64_t host0 = realtimeNs();
  rig.clock.observe(host0 + kClockOffsetNs, host0);
  PulseSender tx;
  std::this_thread::sleep_for(50ms);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(tx.send(tx.next(12, 12)));
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(waitFor([&] { return rig.counters.wheel_received.load() == 2; }));

  if (run("ip link set " + n + " down") != 0) {
    if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but 'ip link set " << n << " down' failed (needs root)";
    GTEST_SKIP() << "cannot take " << n << " down (needs root)";
  }
  std::this_thread::sleep_for(300ms);  // the receiver notices and retries while the link is down
  ASSERT_EQ(run("ip link set " + n + " up"), 0);
  // Keep sending until samples flow again (both sockets reopen on their own).
  bool resumed = false;
  for (int k = 0; k < 150 && !resumed; ++k) {
    tx.send(tx.next(12, 12));
    std::this_thread::sleep_for(20ms);
    resumed = rig.counters.wheel_received.load() >= 4;
  }
  EXPECT_TRUE(resumed) << "no wheel samples after " << n << " came back up";
  EXPECT_EQ(rig.counters.wheel_rejected.load(), 0u);
  EXPECT_LT(rig.stopMs(), 200.0);
}

TEST(DaemonWheelRx, OpeningFailuresNameTheKey) {
  Config c = wheelConfig();
  SensorClock clock;
  c.can.iface = "nosuchcan9";
  try {
    WheelReceiver rx(c, clock);
    FAIL() << "opened a missing interface";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sensors.can.iface"), std::string::npos) << e.what();
  }
  c = wheelConfig();
  c.can.right.signal = "NO_SUCH_SIGNAL";
  try {
    WheelReceiver rx(c, clock);
    FAIL() << "accepted a missing signal";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sensors.can.wheel"), std::string::npos) << e.what();
  }
  c = wheelConfig();
  c.can.dbc = "/nonexistent/wheel.dbc";
  try {
    WheelReceiver rx(c, clock);
    FAIL() << "accepted a missing DBC";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sensors.can.dbc"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace liwo::daemon
