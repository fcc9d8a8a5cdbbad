// Smoke test of the SocketCAN test environment (host vcan0, or the QEMU guest of run-in-vm.sh): a classic CAN
// frame round-trips between two raw sockets on vcan0 with a kernel timestamp, and UDP works over loopback.
// Without vcan0 the tests skip, unless LIWO_REQUIRE_VCAN=1 (as the harness sets), where they fail.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

bool vcanRequired() {
  const char* v = std::getenv("LIWO_REQUIRE_VCAN");
  return v && std::string(v) == "1";
}

// A file descriptor closed on scope exit.
struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Opens a raw CAN socket bound to vcan0, or returns -1 with the reason in *why.
int openVcan(std::string* why) {
  const int s = ::socket(AF_CAN, SOCK_RAW, CAN_RAW);
  if (s < 0) {
    *why = std::string("socket(AF_CAN): ") + std::strerror(errno);
    return -1;
  }
  const unsigned idx = ::if_nametoindex("vcan0");
  if (idx == 0) {
    *why = "no interface vcan0";
    ::close(s);
    return -1;
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(idx);
  if (::bind(s, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    *why = std::string("bind(vcan0): ") + std::strerror(errno);
    ::close(s);
    return -1;
  }
  return s;
}

#define LIWO_OPEN_VCAN_OR_SKIP(var)                                        \
  std::string why_##var;                                                   \
  Fd var(openVcan(&why_##var));                                            \
  if (var.fd < 0) {                                                        \
    if (vcanRequired()) FAIL() << "LIWO_REQUIRE_VCAN=1 but " << why_##var; \
    GTEST_SKIP() << why_##var;                                             \
  }

bool readable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) == 1 && (p.revents & POLLIN);
}

TEST(VcanSmoke, ClassicFrameRoundTripsWithTimestamp) {
  LIWO_OPEN_VCAN_OR_SKIP(tx);
  LIWO_OPEN_VCAN_OR_SKIP(rx);
  const int on = 1;
  ASSERT_EQ(::setsockopt(rx.fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof(on)), 0) << std::strerror(errno);

  can_frame out{};
  out.can_id = 0x123;
  out.len = 4;
  out.data[0] = 0xDE;
  out.data[1] = 0xAD;
  out.data[2] = 0xBE;
  out.data[3] = 0xEF;
  timeval before{};
  ::gettimeofday(&before, nullptr);
  ASSERT_EQ(::write(tx.fd, &out, sizeof(out)), static_cast<ssize_t>(sizeof(out))) << std::strerror(errno);

  ASSERT_TRUE(readable(rx.fd, 2000)) << "frame not received on vcan0 within 2 s";
  can_frame in{};
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timeval))];
  iovec iov{&in, sizeof(in)};
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof(control);
  ASSERT_EQ(::recvmsg(rx.fd, &msg, 0), static_cast<ssize_t>(sizeof(in)));
  EXPECT_EQ(in.can_id, 0x123u);
  EXPECT_EQ(in.len, 4);
  EXPECT_EQ(std::memcmp(in.data, out.data, 4), 0);

  const cmsghdr* c = CMSG_FIRSTHDR(&msg);
  ASSERT_NE(c, nullptr) << "no kernel timestamp";
  ASSERT_EQ(c->cmsg_level, SOL_SOCKET);
  ASSERT_EQ(c->cmsg_type, SO_TIMESTAMP);
  timeval stamp{};
  std::memcpy(&stamp, CMSG_DATA(c), sizeof(stamp));
  const double dt_s = static_cast<double>(stamp.tv_sec - before.tv_sec) + 1e-6 * (stamp.tv_usec - before.tv_usec);
  EXPECT_GE(dt_s, 0.0);
  EXPECT_LT(dt_s, 2.0);

  // The sender does not receive its own frame (no loopback to the sending socket by default).
  EXPECT_FALSE(readable(tx.fd, 50));
}

TEST(VcanSmoke, UdpOverLoopback) {
  Fd rx(::socket(AF_INET, SOCK_DGRAM, 0));
  Fd tx(::socket(AF_INET, SOCK_DGRAM, 0));
  ASSERT_GE(rx.fd, 0);
  ASSERT_GE(tx.fd, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  ASSERT_EQ(::bind(rx.fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0) << std::strerror(errno);
  socklen_t len = sizeof(a);
  ASSERT_EQ(::getsockname(rx.fd, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const char payload[] = "liwo-vm-udp";
  ASSERT_EQ(::sendto(tx.fd, payload, sizeof(payload), 0, reinterpret_cast<const sockaddr*>(&a), sizeof(a)),
            static_cast<ssize_t>(sizeof(payload)))
      << std::strerror(errno);
  ASSERT_TRUE(readable(rx.fd, 2000)) << "UDP datagram not received over loopback (is lo up?)";
  char buf[64] = {};
  ASSERT_EQ(::recv(rx.fd, buf, sizeof(buf), 0), static_cast<ssize_t>(sizeof(payload)));
  EXPECT_STREQ(buf, payload);
}

}  // namespace
