// SocketCAN raw sockets. The kernel reports an interface going down as ENETDOWN (gone: ENODEV) on the socket;
// we then close it and reopen it at reconnect_interval_ns until the interface is up again.
#include "liwo/drivers/socketcan.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <utility>

#include "socket_drops.hpp"

namespace liwo {
namespace {

int64_t realtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

int64_t monotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

bool isLinkError(int err) {
  return err == ENETDOWN || err == ENODEV || err == ENXIO || err == ENETUNREACH;
}

std::string errnoText(int err) {
  return std::string(std::strerror(err)) + " (errno " + std::to_string(err) + ")";
}

void appendText(std::string& s, const char* part) {
  if (!s.empty()) s += "; ";
  s += part;
}

}  // namespace

uint8_t canFdPaddedLength(uint8_t len) {
  static constexpr uint8_t kLens[] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  for (uint8_t l : kLens)
    if (len <= l) return l;
  return 64;
}

CanErrorReport describeCanError(const CanFrame& f) {
  CanErrorReport r;
  const uint32_t c = f.id;
  r.tx_timeout = c & CAN_ERR_TX_TIMEOUT;
  r.lost_arbitration = c & CAN_ERR_LOSTARB;
  r.controller = c & CAN_ERR_CRTL;
  r.protocol = c & CAN_ERR_PROT;
  r.transceiver = c & CAN_ERR_TRX;
  r.no_ack = c & CAN_ERR_ACK;
  r.bus_off = c & CAN_ERR_BUSOFF;
  r.bus_error = c & CAN_ERR_BUSERROR;
  r.restarted = c & CAN_ERR_RESTARTED;
  if (f.len > 1) r.controller_detail = f.data[1];
  if (f.len > 7) {
    r.tx_error_count = f.data[6];
    r.rx_error_count = f.data[7];
  }
  if (r.bus_off) appendText(r.text, "bus-off");
  if (r.restarted) appendText(r.text, "controller restarted");
  if (r.controller) {
    std::string d = "controller:";
    const uint8_t b = r.controller_detail;
    if (b & CAN_ERR_CRTL_RX_OVERFLOW) d += " rx-overflow";
    if (b & CAN_ERR_CRTL_TX_OVERFLOW) d += " tx-overflow";
    if (b & CAN_ERR_CRTL_RX_WARNING) d += " rx-warning";
    if (b & CAN_ERR_CRTL_TX_WARNING) d += " tx-warning";
    if (b & CAN_ERR_CRTL_RX_PASSIVE) d += " rx-passive";
    if (b & CAN_ERR_CRTL_TX_PASSIVE) d += " tx-passive";
    if (b & CAN_ERR_CRTL_ACTIVE) d += " back-to-error-active";
    if (b == 0) d += " unspecified";
    appendText(r.text, d.c_str());
  }
  if (r.tx_timeout) appendText(r.text, "tx timeout");
  if (r.lost_arbitration) appendText(r.text, "lost arbitration");
  if (r.protocol) appendText(r.text, "protocol violation");
  if (r.transceiver) appendText(r.text, "transceiver error");
  if (r.no_ack) appendText(r.text, "no ack");
  if (r.bus_error) appendText(r.text, "bus error");
  if (r.text.empty()) r.text = "error frame without class";
  return r;
}

SocketCan::SocketCan(SocketCanConfig config) : config_(std::move(config)) {
  if (config_.iface.empty() || config_.iface.size() >= IFNAMSIZ)
    throw SocketCanError(EINVAL, "SocketCAN: interface name '" + config_.iface + "' must be 1..15 characters");
  std::string why;
  int err = 0;
  fd_ = openSocket(&why, &err);
  if (fd_ < 0) throw SocketCanError(err, why);
}

SocketCan::~SocketCan() {
  if (fd_ >= 0) ::close(fd_);
}

SocketCan::SocketCan(SocketCan&& o) noexcept
    : config_(std::move(o.config_)),
      fd_(std::exchange(o.fd_, -1)),
      next_reconnect_ns_(o.next_reconnect_ns_),
      rxq_ovfl_seen_(o.rxq_ovfl_seen_),
      stats_(o.stats_),
      last_error_(std::move(o.last_error_)) {}

SocketCan& SocketCan::operator=(SocketCan&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    config_ = std::move(o.config_);
    fd_ = std::exchange(o.fd_, -1);
    next_reconnect_ns_ = o.next_reconnect_ns_;
    rxq_ovfl_seen_ = o.rxq_ovfl_seen_;
    stats_ = o.stats_;
    last_error_ = std::move(o.last_error_);
  }
  return *this;
}

int SocketCan::openSocket(std::string* why, int* err) const {
  const std::string& ifn = config_.iface;
  auto fail = [&](int fd, int e, const std::string& msg) {
    if (fd >= 0) ::close(fd);
    *err = e;
    *why = "SocketCAN " + ifn + ": " + msg + ": " + errnoText(e);
    return -1;
  };
  const int fd = ::socket(AF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (fd < 0) {
    const int e = errno;
    if (e == EAFNOSUPPORT)
      return fail(-1, e,
                  "this kernel has no CAN support (socket(AF_CAN) failed with EAFNOSUPPORT; load the can and "
                  "can-raw modules: modprobe can-raw)");
    return fail(-1, e, "socket(AF_CAN, SOCK_RAW, CAN_RAW) failed");
  }
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, ifn.c_str(), std::min(ifn.size(), sizeof(ifr.ifr_name) - 1));
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
    const int e = errno;
    return fail(fd, e, "no such network interface (for a test bus: ip link add dev " + ifn + " type vcan)");
  }
  const int ifindex = ifr.ifr_ifindex;
  if (::ioctl(fd, SIOCGIFFLAGS, &ifr) < 0) return fail(fd, errno, "SIOCGIFFLAGS failed");
  if (!(ifr.ifr_flags & IFF_UP)) return fail(fd, ENETDOWN, "interface is down (ip link set " + ifn + " up)");

  if (!config_.filters.empty()) {
    std::vector<can_filter> kf;
    for (const auto& f : config_.filters) {
      can_filter k{};
      // The EFF and RTR flag bits are in every mask: a standard filter never matches an extended id, and
      // remote requests never pass.
      if (f.extended) {
        k.can_id = (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
        k.can_mask = (f.mask ? f.mask & CAN_EFF_MASK : CAN_EFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
      } else {
        k.can_id = f.id & CAN_SFF_MASK;
        k.can_mask = (f.mask ? f.mask & CAN_SFF_MASK : CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
      }
      kf.push_back(k);
    }
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, kf.data(),
                     static_cast<socklen_t>(kf.size() * sizeof(can_filter))) < 0)
      return fail(fd, errno, "setting CAN_RAW_FILTER failed");
  }
  const can_err_mask_t err_mask = config_.error_frames ? CAN_ERR_MASK : 0;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0)
    return fail(fd, errno, "setting CAN_RAW_ERR_FILTER failed");
  const int on = 1, own = config_.receive_own ? 1 : 0;
  if (config_.fd && ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) < 0)
    return fail(fd, errno, "enabling CAN_RAW_FD_FRAMES failed (kernel without CAN FD?)");
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own) < 0)
    return fail(fd, errno, "setting CAN_RAW_RECV_OWN_MSGS failed");
  // Privileged processes may exceed net.core.rmem_max; others get what that limit allows.
  if (config_.rcvbuf_bytes > 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &config_.rcvbuf_bytes, sizeof config_.rcvbuf_bytes) < 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &config_.rcvbuf_bytes, sizeof config_.rcvbuf_bytes) < 0)
    return fail(fd, errno, "setting SO_RCVBUF failed");
  // Nanosecond stamps where the kernel offers them, else microseconds.
  // The kernel's count of frames dropped on this socket (full receive buffer), with each frame; best effort.
  (void)::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on) < 0)
    return fail(fd, errno, "enabling SO_TIMESTAMP failed");
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) return fail(fd, errno, "bind failed");
  return fd;
}

void SocketCan::disconnect(int err) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  ++stats_.disconnects;
  last_error_ = "SocketCAN " + config_.iface + ": link lost: " + errnoText(err);
  next_reconnect_ns_ = monotonicNs() + config_.reconnect_interval_ns;
}

bool SocketCan::tryReconnect() {
  if (monotonicNs() < next_reconnect_ns_) return false;
  ++stats_.reconnect_attempts;
  int err = 0;
  fd_ = openSocket(&last_error_, &err);
  if (fd_ < 0) {
    next_reconnect_ns_ = monotonicNs() + config_.reconnect_interval_ns;
    return false;
  }
  ++stats_.reconnects;
  rxq_ovfl_seen_ = 0;  // a new socket counts from 0
  return true;
}

CanReadStatus SocketCan::read(CanFrame& out, int timeout_ms) {
  const int64_t start_ns = monotonicNs();
  if (fd_ < 0 && !tryReconnect()) {
    // Sleep until the next attempt (within the timeout) instead of spinning.
    int64_t wait_ns = std::max<int64_t>(0, next_reconnect_ns_ - start_ns);
    if (timeout_ms >= 0) wait_ns = std::min<int64_t>(wait_ns, int64_t{timeout_ms} * 1000000);
    if (wait_ns > 0) ::poll(nullptr, 0, static_cast<int>((wait_ns + 999999) / 1000000));
    if (!tryReconnect()) return CanReadStatus::Disconnected;
  }
  if (timeout_ms > 0) {  // what is left of the caller's timeout
    const int64_t spent_ms = (monotonicNs() - start_ns) / 1000000;
    timeout_ms = static_cast<int>(std::max<int64_t>(0, timeout_ms - spent_ms));
  }
  pollfd p{fd_, POLLIN, 0};
  const int pr = ::poll(&p, 1, timeout_ms);
  if (pr == 0 || (pr < 0 && errno == EINTR)) {
    detail::accountDropsNow(fd_, &rxq_ovfl_seen_, &stats_.rx_dropped);
    return CanReadStatus::Timeout;
  }
  if (pr < 0) {
    ++stats_.read_errors;
    last_error_ = "SocketCAN " + config_.iface + ": poll failed: " + errnoText(errno);
    return CanReadStatus::Error;
  }
  canfd_frame kf{};
  alignas(cmsghdr) char
      control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(uint32_t))];
  iovec iov{&kf, sizeof kf};
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
  if (n < 0) {
    const int e = errno;
    if (e == EAGAIN || e == EWOULDBLOCK || e == EINTR) {
      detail::accountDropsNow(fd_, &rxq_ovfl_seen_, &stats_.rx_dropped);  // drained: a burst's end too
      return CanReadStatus::Timeout;
    }
    if (isLinkError(e)) {
      disconnect(e);
      return CanReadStatus::Disconnected;
    }
    ++stats_.read_errors;
    last_error_ = "SocketCAN " + config_.iface + ": recvmsg failed: " + errnoText(e);
    return CanReadStatus::Error;
  }
  if ((n != CAN_MTU && n != CANFD_MTU) || (msg.msg_flags & MSG_TRUNC)) {
    ++stats_.truncated;
    return CanReadStatus::Error;
  }
  CanFrame f;
  f.t_ns = 0;
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SO_RXQ_OVFL) {
      uint32_t drops = 0;
      std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
      detail::accountDrops(drops, &rxq_ovfl_seen_, &stats_.rx_dropped);
    } else if (c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      f.t_ns = static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
    } else if (c->cmsg_type == SCM_TIMESTAMP) {
      timeval tv{};
      std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
      f.t_ns = static_cast<int64_t>(tv.tv_sec) * 1000000000 + static_cast<int64_t>(tv.tv_usec) * 1000;
    }
  }
  if (f.t_ns == 0) {
    ++stats_.missing_timestamps;
    f.t_ns = realtimeNs();
  }
  f.fd = n == CANFD_MTU;
  f.error = kf.can_id & CAN_ERR_FLAG;
  f.extended = !f.error && (kf.can_id & CAN_EFF_FLAG);
  f.rtr = !f.error && (kf.can_id & CAN_RTR_FLAG);
  f.id = f.error ? kf.can_id & CAN_ERR_MASK : f.extended ? kf.can_id & CAN_EFF_MASK : kf.can_id & CAN_SFF_MASK;
  f.len = std::min<uint8_t>(kf.len, f.fd ? 64 : 8);
  f.fd_flags = f.fd ? static_cast<uint8_t>(kf.flags & (CANFD_BRS | CANFD_ESI)) : 0;
  std::memcpy(f.data.data(), kf.data, f.len);
  out = f;
  if (f.error) {
    const CanErrorReport r = describeCanError(f);
    ++stats_.error_frames;
    stats_.bus_off += r.bus_off;
    stats_.controller_problems += r.controller;
    stats_.restarted += r.restarted;
    stats_.tx_timeouts += r.tx_timeout;
    stats_.lost_arbitration += r.lost_arbitration;
    stats_.protocol_violations += r.protocol;
    stats_.transceiver_errors += r.transceiver;
    stats_.no_ack += r.no_ack;
    stats_.bus_errors += r.bus_error;
    last_error_ = "SocketCAN " + config_.iface + ": " + r.text;
    return CanReadStatus::ErrorFrame;
  }
  ++stats_.frames_rx;
  stats_.fd_frames_rx += f.fd;
  return CanReadStatus::Frame;
}

bool SocketCan::send(const CanFrame& f) {
  if (fd_ < 0 && !tryReconnect()) {
    ++stats_.send_failures;
    return false;
  }
  if ((f.fd && (!config_.fd || f.len > 64 || f.rtr)) || (!f.fd && f.len > 8) || f.error) {
    ++stats_.send_failures;
    last_error_ = "SocketCAN " + config_.iface + ": frame not sendable (FD disabled, too long, or error frame)";
    return false;
  }
  canfd_frame kf{};
  kf.can_id = f.extended ? (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG : f.id & CAN_SFF_MASK;
  if (f.rtr) kf.can_id |= CAN_RTR_FLAG;
  kf.len = f.fd ? canFdPaddedLength(f.len) : f.len;
  if (f.fd) kf.flags = static_cast<uint8_t>(f.fd_flags & (CANFD_BRS | CANFD_ESI));
  std::memcpy(kf.data, f.data.data(), f.len);
  const size_t size = f.fd ? CANFD_MTU : CAN_MTU;
  const ssize_t n = ::write(fd_, &kf, size);
  if (n == static_cast<ssize_t>(size)) {
    ++stats_.frames_tx;
    return true;
  }
  const int e = n < 0 ? errno : EIO;
  ++stats_.send_failures;
  last_error_ = "SocketCAN " + config_.iface + ": write failed: " + errnoText(e);
  if (isLinkError(e)) disconnect(e);
  return false;
}

}  // namespace liwo
