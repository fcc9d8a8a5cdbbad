#pragma once
// The kernel's count of datagrams/frames it dropped for one socket (receive buffer full). SO_RXQ_OVFL hands it
// over only with the next delivered packet, so drops at the end of a burst would stay unseen; SO_MEMINFO reads it
// now.
#include <linux/sock_diag.h>
#include <sys/socket.h>

#include <cstdint>
#include <cstring>

namespace liwo::detail {

// The socket's cumulative drop counter (sk_drops), or false if the kernel does not tell.
inline bool socketDropsNow(int fd, uint32_t* drops) {
  uint32_t mem[SK_MEMINFO_VARS] = {};
  socklen_t len = sizeof mem;
  if (::getsockopt(fd, SOL_SOCKET, SO_MEMINFO, mem, &len) != 0 || len < (SK_MEMINFO_DROPS + 1) * sizeof(uint32_t))
    return false;
  *drops = mem[SK_MEMINFO_DROPS];
  return true;
}

// Adds to *total what the cumulative counter `now` has gained since *seen. A packet's SO_RXQ_OVFL value is the
// counter when it was queued, which may be older than one already read via SO_MEMINFO: never count backwards.
template <typename Total>
void accountDrops(uint32_t now, uint32_t* seen, Total* total) {
  const auto gained = static_cast<int32_t>(now - *seen);  // the counter wraps at 2^32
  if (gained <= 0) return;
  *total += static_cast<Total>(gained);
  *seen = now;
}

// For a socket just found empty: the counter now, accounted as above (nothing if the kernel does not tell).
template <typename Total>
void accountDropsNow(int fd, uint32_t* seen, Total* total) {
  if (uint32_t now = 0; socketDropsNow(fd, &now)) accountDrops(now, seen, total);
}

}  // namespace liwo::detail
