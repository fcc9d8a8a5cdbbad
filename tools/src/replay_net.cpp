// Unconnected UDP sending to one address on many ports, and the optional real-time priority of the sender.
#include "liwo/tools/replay_net.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sched.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>

namespace liwo::replay {

UdpFanout::UdpFanout(const std::string& dest, int sndbuf_bytes) {
  auto* v4 = reinterpret_cast<sockaddr_in*>(&addr_);
  auto* v6 = reinterpret_cast<sockaddr_in6*>(&addr_);
  if (inet_pton(AF_INET, dest.c_str(), &v4->sin_addr) == 1) {
    v4->sin_family = AF_INET;
    addr_len_ = sizeof(sockaddr_in);
  } else if (inet_pton(AF_INET6, dest.c_str(), &v6->sin6_addr) == 1) {
    v6->sin6_family = AF_INET6;
    addr_len_ = sizeof(sockaddr_in6);
  } else {
    throw std::invalid_argument("--dest: '" + dest + "' is not a numeric IPv4 or IPv6 address");
  }
  fd_ = UniqueFd(::socket(addr_.ss_family, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (fd_.get() < 0) throw std::system_error(errno, std::generic_category(), "socket for " + dest);
  // A LiDAR burst must not hit a full send buffer (ENOBUFS/EAGAIN are counted, but better avoided).
  setsockopt(fd_.get(), SOL_SOCKET, SO_SNDBUF, &sndbuf_bytes, sizeof sndbuf_bytes);
}

bool UdpFanout::send(uint16_t port, std::span<const uint8_t> bytes) {
  if (addr_.ss_family == AF_INET)
    reinterpret_cast<sockaddr_in*>(&addr_)->sin_port = htons(port);
  else
    reinterpret_cast<sockaddr_in6*>(&addr_)->sin6_port = htons(port);
  const ssize_t n =
      ::sendto(fd_.get(), bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&addr_), addr_len_);
  if (n == static_cast<ssize_t>(bytes.size())) return true;
  last_errno_ = n < 0 ? errno : EMSGSIZE;
  return false;
}

std::string setRealtimePriority(int priority) {
  sched_param p{};
  p.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &p) != 0)
    return std::string("SCHED_FIFO ") + std::to_string(priority) + ": " + std::strerror(errno) +
           " (needs CAP_SYS_NICE or an rtprio limit)";
  return "";
}

}  // namespace liwo::replay
