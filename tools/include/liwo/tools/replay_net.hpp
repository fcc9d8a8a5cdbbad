#pragma once
// The replay's UDP side: one unconnected socket sending to dest:port for every port. Unconnected on purpose:
// a connected socket reports the ICMP "port unreachable" of an earlier datagram as a failure of the next send
// (ECONNREFUSED), which would turn "nobody listens yet" into every other datagram lost.
#include <sys/socket.h>

#include <cstdint>
#include <span>
#include <string>

#include "liwo/drivers/udp_receiver.hpp"

namespace liwo::replay {

class UdpFanout {
 public:
  // dest: numeric IPv4 or IPv6 address. Throws std::system_error / std::invalid_argument naming it.
  explicit UdpFanout(const std::string& dest, int sndbuf_bytes = 4 << 20);
  bool send(uint16_t port, std::span<const uint8_t> bytes);  // false on failure (errno kept in lastErrno())
  int lastErrno() const { return last_errno_; }

 private:
  UniqueFd fd_;
  sockaddr_storage addr_{};
  socklen_t addr_len_ = 0;
  int last_errno_ = 0;
};

// Puts the calling process under SCHED_FIFO at `priority` (1..99); "" on success, else why not.
std::string setRealtimePriority(int priority);

}  // namespace liwo::replay
