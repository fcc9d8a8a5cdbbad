// SocketCAN on a real kernel bus (vcan0): classic, extended, RTR and CAN FD frames between two sockets, kernel
// filters, kernel timestamps, error-frame subscription, and reconnection across `ip link set vcan0 down/up`.
// Needs a kernel with can, can-raw, vcan (tests/vm/run-in-vm.sh provides one). Without vcan0 it skips, or fails
// when LIWO_REQUIRE_VCAN=1. It creates vcan0 itself if it may (root); the down/up test needs root as well.
#include "liwo/drivers/socketcan.hpp"

#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

namespace liwo {
namespace {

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

int64_t realtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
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

#define LIWO_REQUIRE_VCAN_OR_SKIP()                                                                         \
  do {                                                                                                      \
    const std::string why = prepareVcan();                                                                  \
    if (!why.empty()) {                                                                                     \
      if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but " << why;                                       \
      GTEST_SKIP() << "SocketCAN test skipped: " << why << " (run tests/vm/run-in-vm.sh, or set up vcan0)"; \
    }                                                                                                       \
  } while (0)

SocketCanConfig cfg() {
  SocketCanConfig c;
  c.iface = iface();
  c.reconnect_interval_ns = 50'000'000;
  return c;
}

// Reads until a data or error frame (or the time runs out).
CanReadStatus readFrame(SocketCan& s, CanFrame& f, int timeout_ms = 1000) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  CanReadStatus st = CanReadStatus::Timeout;
  while (std::chrono::steady_clock::now() < end) {
    st = s.read(f, 100);
    if (st == CanReadStatus::Frame || st == CanReadStatus::ErrorFrame) return st;
  }
  return st;
}

void drain(SocketCan& s) {
  CanFrame f;
  while (s.read(f, 20) != CanReadStatus::Timeout) {
  }
}

CanFrame makeFrame(uint32_t id, uint8_t len, bool extended = false, bool fd = false) {
  CanFrame f;
  f.id = id;
  f.len = len;
  f.extended = extended;
  f.fd = fd;
  for (uint8_t k = 0; k < len; ++k) f.data[k] = static_cast<uint8_t>(k * 7 + id);
  return f;
}

TEST(SocketCanVm, ClassicExtendedRemoteAndFdFramesWithKernelTimestamps) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  SocketCan rx(cfg());
  SocketCan tx(cfg());
  drain(rx);
  CanFrame fd_brs = makeFrame(0x456, 64, false, true);
  fd_brs.fd_flags = 0x1;  // CANFD_BRS
  CanFrame rtr = makeFrame(0x321, 0);
  rtr.rtr = true;
  rtr.len = 4;
  const CanFrame sent[] = {makeFrame(0x123, 8), makeFrame(0x1ABCDEF0, 3, true), fd_brs, makeFrame(0x7FF, 0), rtr};
  int64_t last_t = 0;
  for (const CanFrame& s : sent) {
    const int64_t before = realtimeNs();
    ASSERT_TRUE(tx.send(s)) << tx.lastError();
    CanFrame got;
    ASSERT_EQ(readFrame(rx, got), CanReadStatus::Frame) << rx.lastError();
    const int64_t after = realtimeNs();
    EXPECT_EQ(got.id, s.id);
    EXPECT_EQ(got.extended, s.extended);
    EXPECT_EQ(got.fd, s.fd);
    EXPECT_EQ(got.rtr, s.rtr);
    EXPECT_FALSE(got.error);
    EXPECT_EQ(got.len, s.len);
    EXPECT_EQ(got.fd_flags, s.fd_flags);
    if (!s.rtr) {
      EXPECT_EQ(0, std::memcmp(got.data.data(), s.data.data(), s.len));
    }
    // The kernel stamped the frame between our send and our read.
    EXPECT_GE(got.t_ns, before - 1000);
    EXPECT_LE(got.t_ns, after);
    EXPECT_GE(got.t_ns, last_t);
    last_t = got.t_ns;
  }
  EXPECT_EQ(rx.stats().missing_timestamps, 0);
  EXPECT_EQ(rx.stats().frames_rx, 5);
  EXPECT_EQ(rx.stats().fd_frames_rx, 1);
  EXPECT_EQ(tx.stats().frames_tx, 5);

  // An FD payload of 13 bytes goes out padded to 16.
  ASSERT_TRUE(tx.send(makeFrame(0x100, 13, false, true)));
  CanFrame got;
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::Frame);
  EXPECT_EQ(got.len, 16);
  EXPECT_EQ(got.data[12], static_cast<uint8_t>(12 * 7 + 0x100));
  EXPECT_EQ(got.data[13], 0);
  // The sender does not see its own frames unless asked.
  EXPECT_EQ(tx.read(got, 50), CanReadStatus::Timeout);
}

// A burst larger than the receive buffer: the kernel drops the tail, and those drops are counted although no later
// frame carries the count (SO_RXQ_OVFL); a later frame does not count them again.
TEST(SocketCanVm, KernelDropsAtTheEndOfABurstAreCounted) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  SocketCanConfig small = cfg();
  small.rcvbuf_bytes = 1;  // the kernel's minimum: a handful of frames
  SocketCan rx(small);
  SocketCan tx(cfg());
  drain(rx);
  constexpr int kBurst = 200;
  for (int i = 0; i < kBurst; ++i) ASSERT_TRUE(tx.send(makeFrame(0x200, 8))) << i << ": " << tx.lastError();
  drain(rx);
  EXPECT_GT(rx.stats().rx_dropped, 0);
  EXPECT_LT(rx.stats().frames_rx, kBurst);
  EXPECT_EQ(rx.stats().frames_rx + rx.stats().rx_dropped, kBurst);
  ASSERT_TRUE(tx.send(makeFrame(0x201, 8)));
  drain(rx);
  EXPECT_EQ(rx.stats().frames_rx + rx.stats().rx_dropped, kBurst + 1);

  // A larger buffer holds the whole burst.
  SocketCanConfig large = cfg();
  large.rcvbuf_bytes = 1 << 20;
  SocketCan rx2(large);
  for (int i = 0; i < kBurst; ++i) ASSERT_TRUE(tx.send(makeFrame(0x202, 8))) << i << ": " << tx.lastError();
  drain(rx2);
  EXPECT_EQ(rx2.stats().frames_rx, kBurst);
  EXPECT_EQ(rx2.stats().rx_dropped, 0);
}

TEST(SocketCanVm, KernelFiltersPassOnlyTheConfiguredIds) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  SocketCanConfig c = cfg();
  c.filters = {{0x4A0, 0, false}, {0x18FEF100, 0, true}};
  SocketCan rx(c);
  SocketCanConfig classic = cfg();
  classic.fd = false;
  SocketCan rx_classic(classic);
  SocketCan tx(cfg());
  CanFrame rtr = makeFrame(0x4A0, 0);
  rtr.rtr = true;
  const CanFrame sent[] = {makeFrame(0x4A1, 8),
                           makeFrame(0x4A0, 8, true),
                           rtr,
                           makeFrame(0x18FEF101, 8, true),
                           makeFrame(0x4A0, 8),
                           makeFrame(0x18FEF100, 8, true),
                           makeFrame(0x4A0, 12, false, true)};
  for (const CanFrame& s : sent) ASSERT_TRUE(tx.send(s)) << tx.lastError();
  CanFrame got;
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::Frame);
  EXPECT_EQ(got.id, 0x4A0u);
  EXPECT_FALSE(got.extended);
  EXPECT_FALSE(got.rtr);
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::Frame);
  EXPECT_EQ(got.id, 0x18FEF100u);
  EXPECT_TRUE(got.extended);
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::Frame);  // FD frames pass the same filter
  EXPECT_EQ(got.id, 0x4A0u);
  EXPECT_TRUE(got.fd);
  EXPECT_EQ(rx.read(got, 200), CanReadStatus::Timeout);
  // A socket without CAN_RAW_FD_FRAMES receives the six classic frames only, and cannot send FD.
  int classic_frames = 0;
  while (readFrame(rx_classic, got, 300) == CanReadStatus::Frame) {
    EXPECT_FALSE(got.fd);
    ++classic_frames;
  }
  EXPECT_EQ(classic_frames, 6);
  EXPECT_FALSE(rx_classic.send(makeFrame(0x1, 12, false, true)));
}

TEST(SocketCanVm, ErrorFramesReachOnlySubscribedSockets) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  SocketCan rx(cfg());
  SocketCanConfig quiet = cfg();
  quiet.error_frames = false;
  SocketCan rx_quiet(quiet);
  // vcan has no controller to raise errors: inject what a controller driver would, through a raw socket.
  const int raw = ::socket(AF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(raw, 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex(iface().c_str()));
  ASSERT_EQ(::bind(raw, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0) << std::strerror(errno);
  can_frame e{};
  e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL;
  e.len = CAN_ERR_DLC;
  e.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  const ssize_t n = ::write(raw, &e, sizeof e);
  ASSERT_EQ(n, static_cast<ssize_t>(sizeof e)) << "injecting an error frame failed: " << std::strerror(errno);
  can_frame restart{};
  restart.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  restart.len = CAN_ERR_DLC;
  ASSERT_EQ(::write(raw, &restart, sizeof restart), static_cast<ssize_t>(sizeof restart));
  ::close(raw);
  CanFrame got;
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::ErrorFrame) << rx.lastError();
  EXPECT_TRUE(got.error);
  EXPECT_EQ(got.id, CAN_ERR_BUSOFF | CAN_ERR_CRTL);
  EXPECT_NE(rx.lastError().find("bus-off"), std::string::npos) << rx.lastError();
  EXPECT_NE(rx.lastError().find("tx-passive"), std::string::npos) << rx.lastError();
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::ErrorFrame);
  EXPECT_EQ(got.id, CAN_ERR_RESTARTED);
  EXPECT_EQ(rx.stats().error_frames, 2);
  EXPECT_EQ(rx.stats().bus_off, 1);
  EXPECT_EQ(rx.stats().controller_problems, 1);
  EXPECT_EQ(rx.stats().restarted, 1);
  EXPECT_EQ(rx.stats().frames_rx, 0);
  EXPECT_EQ(rx_quiet.read(got, 200), CanReadStatus::Timeout);
}

TEST(SocketCanVm, ReconnectsWhenTheInterfaceGoesDownAndUp) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  const std::string n = iface();
  SocketCan rx(cfg());
  SocketCan tx(cfg());
  ASSERT_TRUE(tx.send(makeFrame(0x10, 1)));
  CanFrame got;
  ASSERT_EQ(readFrame(rx, got), CanReadStatus::Frame);

  if (run("ip link set " + n + " down") != 0) {
    if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but 'ip link set " << n << " down' failed (needs root)";
    GTEST_SKIP() << "cannot take " << n << " down (needs root)";
  }
  CanReadStatus st = CanReadStatus::Timeout;
  for (int k = 0; k < 20 && st != CanReadStatus::Disconnected; ++k) st = rx.read(got, 100);
  EXPECT_EQ(st, CanReadStatus::Disconnected) << rx.lastError();
  EXPECT_FALSE(rx.connected());
  EXPECT_NE(rx.lastError().find("link lost"), std::string::npos) << rx.lastError();
  EXPECT_FALSE(tx.send(makeFrame(0x11, 1)));                  // ENETDOWN
  EXPECT_EQ(rx.read(got, 100), CanReadStatus::Disconnected);  // reopening fails while down

  ASSERT_EQ(run("ip link set " + n + " up"), 0);
  // Both sides reopen on their own; a frame sent after that arrives.
  bool delivered = false;
  for (int k = 0; k < 40 && !delivered; ++k) {
    rx.read(got, 50);
    if (!rx.connected()) continue;
    if (!tx.send(makeFrame(0x12, 2))) continue;
    delivered = readFrame(rx, got, 500) == CanReadStatus::Frame && got.id == 0x12;
  }
  EXPECT_TRUE(delivered) << rx.lastError() << " / " << tx.lastError();
  EXPECT_TRUE(rx.connected());
  EXPECT_GE(rx.stats().disconnects, 1);
  EXPECT_GE(rx.stats().reconnects, 1);
  EXPECT_GE(rx.stats().reconnect_attempts, 2);
  EXPECT_GE(tx.stats().send_failures, 1);
}

}  // namespace
}  // namespace liwo
