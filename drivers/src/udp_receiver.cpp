#include "liwo/drivers/udp_receiver.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "socket_drops.hpp"

namespace liwo {
namespace {

// Parses a numeric IPv4 or IPv6 address; port in network order. False if it is neither.
bool parseAddress(const std::string& text, uint16_t port, sockaddr_storage* out, socklen_t* len) {
  *out = {};
  auto* v4 = reinterpret_cast<sockaddr_in*>(out);
  if (::inet_pton(AF_INET, text.c_str(), &v4->sin_addr) == 1) {
    v4->sin_family = AF_INET;
    v4->sin_port = htons(port);
    *len = sizeof(sockaddr_in);
    return true;
  }
  auto* v6 = reinterpret_cast<sockaddr_in6*>(out);
  if (::inet_pton(AF_INET6, text.c_str(), &v6->sin6_addr) == 1) {
    v6->sin6_family = AF_INET6;
    v6->sin6_port = htons(port);
    *len = sizeof(sockaddr_in6);
    return true;
  }
  return false;
}

sockaddr_storage parseOrThrow(const std::string& text, uint16_t port, socklen_t* len, const char* what) {
  sockaddr_storage a{};
  if (!parseAddress(text, port, &a, len))
    throw std::invalid_argument(std::string(what) + ": '" + text + "' is not a numeric IPv4/IPv6 address");
  return a;
}

[[noreturn]] void throwErrno(const std::string& what) {
  throw std::system_error(errno, std::generic_category(), what);
}

void setInt(int fd, int level, int name, int value, const std::string& what) {
  if (::setsockopt(fd, level, name, &value, sizeof(value)) != 0) throwErrno(what);
}

constexpr size_t kControlBytes = CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(uint32_t));

}  // namespace

void UniqueFd::reset(int fd) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = fd;
}

std::string formatAddress(const sockaddr_storage& a) {
  char buf[INET6_ADDRSTRLEN] = {};
  if (a.ss_family == AF_INET) {
    const auto& v4 = reinterpret_cast<const sockaddr_in&>(a);
    ::inet_ntop(AF_INET, &v4.sin_addr, buf, sizeof(buf));
    std::string s(buf);  // appended step by step: g++ 12 warns (-Wrestrict) on chained operator+
    s += ':';
    s += std::to_string(ntohs(v4.sin_port));
    return s;
  }
  if (a.ss_family == AF_INET6) {
    const auto& v6 = reinterpret_cast<const sockaddr_in6&>(a);
    ::inet_ntop(AF_INET6, &v6.sin6_addr, buf, sizeof(buf));
    std::string s = "[";
    s += buf;
    s += "]:";
    s += std::to_string(ntohs(v6.sin6_port));
    return s;
  }
  return "?";
}

UdpReceiver::UdpReceiver(const UdpReceiverConfig& config) : config_(config) {
  if (config_.batch == 0 || config_.max_datagram_bytes == 0)
    throw std::invalid_argument("UdpReceiver: batch and max_datagram_bytes must be > 0");
  const std::string where = "UdpReceiver " + config_.bind_address + ":" + std::to_string(config_.port);
  socklen_t bind_len = 0;
  const sockaddr_storage bind_addr = parseOrThrow(config_.bind_address, config_.port, &bind_len, where.c_str());
  if (!config_.allowed_source.empty()) {
    socklen_t l = 0;
    allowed_ = parseOrThrow(config_.allowed_source, 0, &l, (where + " allowed_source").c_str());
    if (allowed_.ss_family != bind_addr.ss_family)
      throw std::invalid_argument(where + ": allowed_source is not of the bound address family");
    filter_source_ = true;
  }

  fd_.reset(::socket(bind_addr.ss_family, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd_.get() < 0) throwErrno(where + ": socket");
  wake_fd_.reset(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK));
  if (wake_fd_.get() < 0) throwErrno(where + ": eventfd");
  const int fd = fd_.get();
  // Privileged processes may exceed net.core.rmem_max; others get what the limit allows.
  if (::setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &config_.rcvbuf_bytes, sizeof(int)) != 0)
    setInt(fd, SOL_SOCKET, SO_RCVBUF, config_.rcvbuf_bytes, where + ": SO_RCVBUF");
  socklen_t ol = sizeof(rcvbuf_granted_);
  if (::getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf_granted_, &ol) != 0) throwErrno(where + ": SO_RCVBUF");
  setInt(fd, SOL_SOCKET, SO_TIMESTAMPNS, 1, where + ": SO_TIMESTAMPNS");
  setInt(fd, SOL_SOCKET, SO_RXQ_OVFL, 1, where + ": SO_RXQ_OVFL");
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&bind_addr), bind_len) != 0) throwErrno(where + ": bind");
  sockaddr_storage bound{};
  socklen_t bl = sizeof(bound);
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &bl) != 0) throwErrno(where + ": getsockname");
  port_ = ntohs(bound.ss_family == AF_INET ? reinterpret_cast<const sockaddr_in&>(bound).sin_port
                                           : reinterpret_cast<const sockaddr_in6&>(bound).sin6_port);

  const size_t n = config_.batch;
  control_stride_ = kControlBytes;
  data_.assign(n * config_.max_datagram_bytes, 0);
  control_.assign(n * control_stride_, 0);
  iov_.resize(n);
  msgs_.resize(n);
  names_.resize(n);
  out_.resize(n);
}

bool UdpReceiver::acceptSource(const sockaddr_storage& from) const {
  if (!filter_source_) return true;
  if (from.ss_family != allowed_.ss_family) return false;
  if (from.ss_family == AF_INET)
    return reinterpret_cast<const sockaddr_in&>(from).sin_addr.s_addr ==
           reinterpret_cast<const sockaddr_in&>(allowed_).sin_addr.s_addr;
  return std::memcmp(&reinterpret_cast<const sockaddr_in6&>(from).sin6_addr,
                     &reinterpret_cast<const sockaddr_in6&>(allowed_).sin6_addr, sizeof(in6_addr)) == 0;
}

void UdpReceiver::interrupt() {
  const uint64_t one = 1;
  [[maybe_unused]] const ssize_t r = ::write(wake_fd_.get(), &one, sizeof(one));  // full counter: already woken
}

std::span<const UdpDatagram> UdpReceiver::receive(int timeout_ms) {
  if (fd_.get() < 0) return {};  // moved from
  pollfd p[2] = {{fd_.get(), POLLIN, 0}, {wake_fd_.get(), POLLIN, 0}};
  const int ready = ::poll(p, 2, timeout_ms);
  if (ready < 0) {
    if (errno != EINTR) ++stats_.errors;
    return {};
  }
  if (p[1].revents & POLLIN) {
    uint64_t v = 0;
    [[maybe_unused]] const ssize_t r = ::read(wake_fd_.get(), &v, sizeof(v));
    return {};
  }
  if (!(p[0].revents & POLLIN)) {
    detail::accountDropsNow(fd_.get(), &last_ovfl_, &stats_.kernel_drops);  // idle: a burst's end too
    return {};
  }

  const size_t n = config_.batch;
  for (size_t i = 0; i < n; ++i) {  // the kernel overwrote lengths last time: reset them
    iov_[i].iov_base = data_.data() + i * config_.max_datagram_bytes;
    iov_[i].iov_len = config_.max_datagram_bytes;
    msghdr& h = msgs_[i].msg_hdr;
    h = {};
    h.msg_name = &names_[i];
    h.msg_namelen = sizeof(sockaddr_storage);
    h.msg_iov = &iov_[i];
    h.msg_iovlen = 1;
    h.msg_control = control_.data() + i * control_stride_;
    h.msg_controllen = control_stride_;
    msgs_[i].msg_len = 0;
  }
  const int got = ::recvmmsg(fd_.get(), msgs_.data(), static_cast<unsigned>(n), MSG_DONTWAIT, nullptr);
  if (got < 0) {
    if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
      ++stats_.errors;
    } else {
      detail::accountDropsNow(fd_.get(), &last_ovfl_, &stats_.kernel_drops);  // drained: a burst's end too
    }
    return {};
  }
  ++stats_.batches;

  size_t kept = 0;
  for (int i = 0; i < got; ++i) {
    msghdr& h = msgs_[static_cast<size_t>(i)].msg_hdr;
    int64_t t_ns = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&h); c != nullptr; c = CMSG_NXTHDR(&h, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts{};
        std::memcpy(&ts, CMSG_DATA(c), sizeof(ts));
        t_ns = static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        uint32_t drops = 0;
        std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
        detail::accountDrops(drops, &last_ovfl_, &stats_.kernel_drops);
      }
    }
    const size_t len = msgs_[static_cast<size_t>(i)].msg_len;
    if (h.msg_flags & MSG_TRUNC) {
      ++stats_.oversized;
      continue;
    }
    if (!acceptSource(names_[static_cast<size_t>(i)])) {
      ++stats_.wrong_source;
      continue;
    }
    if (len < config_.min_datagram_bytes) {
      ++stats_.malformed;
      continue;
    }
    if (t_ns == 0) ++stats_.no_timestamp;
    UdpDatagram& d = out_[kept++];
    d.bytes = {static_cast<const uint8_t*>(iov_[static_cast<size_t>(i)].iov_base), len};
    d.kernel_t_ns = t_ns;
    d.source = names_[static_cast<size_t>(i)];
    ++stats_.datagrams;
    stats_.bytes += len;
  }
  return {out_.data(), kept};
}

UdpSender::UdpSender(const std::string& dest_address, uint16_t dest_port, const std::string& source_address) {
  const std::string where = "UdpSender -> " + dest_address + ":" + std::to_string(dest_port);
  socklen_t dl = 0;
  const sockaddr_storage dest = parseOrThrow(dest_address, dest_port, &dl, where.c_str());
  fd_.reset(::socket(dest.ss_family, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (fd_.get() < 0) throwErrno(where + ": socket");
  if (!source_address.empty()) {
    socklen_t sl = 0;
    const sockaddr_storage src = parseOrThrow(source_address, 0, &sl, (where + " source").c_str());
    if (::bind(fd_.get(), reinterpret_cast<const sockaddr*>(&src), sl) != 0)
      throwErrno(where + ": bind " + source_address);
  }
  if (::connect(fd_.get(), reinterpret_cast<const sockaddr*>(&dest), dl) != 0) throwErrno(where + ": connect");
}

bool UdpSender::send(std::span<const uint8_t> bytes) {
  if (::send(fd_.get(), bytes.data(), bytes.size(), 0) == static_cast<ssize_t>(bytes.size())) {
    ++sent_;
    return true;
  }
  ++failed_;
  return false;
}

size_t UdpSender::sendMany(std::span<const std::vector<uint8_t>> datagrams) {
  constexpr size_t kChunk = 64;  // sendmmsg per chunk: a fixed array on the stack, no allocation
  size_t done = 0;
  while (done < datagrams.size()) {
    iovec iov[kChunk];
    mmsghdr msgs[kChunk] = {};
    const size_t n = std::min(kChunk, datagrams.size() - done);
    for (size_t i = 0; i < n; ++i) {
      const auto& d = datagrams[done + i];
      iov[i].iov_base = const_cast<uint8_t*>(d.data());
      iov[i].iov_len = d.size();
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
    }
    const int r = ::sendmmsg(fd_.get(), msgs, static_cast<unsigned>(n), 0);
    if (r <= 0) {
      failed_ += datagrams.size() - done;
      break;
    }
    done += static_cast<size_t>(r);
    sent_ += static_cast<size_t>(r);
  }
  return done;
}

}  // namespace liwo
