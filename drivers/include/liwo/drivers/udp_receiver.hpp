#pragma once
// One UDP socket per sensor: batch reception (recvmmsg into buffers allocated once), kernel receive timestamps
// (SO_TIMESTAMPNS), kernel drop counting (SO_RXQ_OVFL), oversized/runt and foreign-source datagrams dropped and
// counted, and a poll timeout plus interrupt() so the receiving thread can stop cleanly. UdpSender is the
// matching small sender (tests, liwo-replay). IPv4 and IPv6 literals; no name resolution.
#include <sys/socket.h>  // sockaddr_storage, mmsghdr (g++ defines _GNU_SOURCE)
#include <sys/uio.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace liwo {

// An owned file descriptor: closed on destruction, moved not copied.
class UniqueFd {
 public:
  UniqueFd() = default;
  explicit UniqueFd(int fd) : fd_(fd) {}
  ~UniqueFd() { reset(); }
  UniqueFd(UniqueFd&& o) noexcept : fd_(o.release()) {}
  UniqueFd& operator=(UniqueFd&& o) noexcept {
    if (this != &o) reset(o.release());
    return *this;
  }
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  int get() const { return fd_; }
  int release() {
    const int f = fd_;
    fd_ = -1;
    return f;
  }
  void reset(int fd = -1);

 private:
  int fd_ = -1;
};

struct UdpReceiverConfig {
  std::string bind_address = "127.0.0.1";  // numeric IPv4/IPv6; "0.0.0.0" or "::" for every interface
  uint16_t port = 0;                       // 0: the kernel picks one (tests); see UdpReceiver::port()
  std::string allowed_source;              // empty: any sender; else only this address (any port)
  int rcvbuf_bytes = 4 << 20;              // requested SO_RCVBUF; what was granted: rcvbufBytes()
  size_t max_datagram_bytes = 2048;        // longer datagrams are dropped and counted oversized
  size_t min_datagram_bytes = 1;           // shorter ones are dropped and counted malformed
  size_t batch = 64;                       // datagrams per recvmmsg call
};

// One received datagram. bytes points into the receiver's buffers: valid until the next receive().
struct UdpDatagram {
  std::span<const uint8_t> bytes;
  int64_t kernel_t_ns = 0;  // when the kernel received it (CLOCK_REALTIME, SO_TIMESTAMPNS); 0 if missing
  sockaddr_storage source{};
};

struct UdpReceiverStats {
  uint64_t datagrams = 0;  // delivered by receive()
  uint64_t bytes = 0;      // payload bytes delivered
  uint64_t batches = 0;    // recvmmsg calls that returned data
  uint64_t kernel_drops =
      0;                   // dropped by the kernel, socket buffer full (SO_RXQ_OVFL, and SO_MEMINFO once drained)
  uint64_t oversized = 0;  // longer than max_datagram_bytes (truncated by the kernel), dropped
  uint64_t malformed = 0;  // shorter than min_datagram_bytes, plus what the consumer reports via countMalformed()
  uint64_t wrong_source = 0;  // from an address other than allowed_source, dropped
  uint64_t no_timestamp = 0;  // delivered without a kernel timestamp (kernel_t_ns = 0)
  uint64_t errors = 0;        // recvmmsg/poll failures other than EAGAIN/EINTR
};

class UdpReceiver {
 public:
  // Opens and binds; throws std::system_error (or std::invalid_argument for a bad config) with the address.
  explicit UdpReceiver(const UdpReceiverConfig& config);

  // Waits up to timeout_ms (-1: forever) for data or interrupt(), then reads up to config.batch datagrams
  // without blocking. Empty on timeout, interrupt or error. No allocation.
  std::span<const UdpDatagram> receive(int timeout_ms);

  // Wakes a receive() blocked in another thread (thread-safe, async-signal-safe). Sticky: if no receive() is
  // waiting, the next one returns at once, so "set stop flag, interrupt()" never misses the receiving thread.
  void interrupt();

  // The consumer found a delivered datagram malformed (bad magic, CRC...): keep one count per socket.
  void countMalformed(uint64_t n = 1) { stats_.malformed += n; }

  uint16_t port() const { return port_; }              // the bound port (useful with port 0)
  int rcvbufBytes() const { return rcvbuf_granted_; }  // SO_RCVBUF as the kernel reports it (it doubles requests)
  const UdpReceiverStats& stats() const { return stats_; }  // read from the receiving thread
  const UdpReceiverConfig& config() const { return config_; }
  int fd() const { return fd_.get(); }

 private:
  bool acceptSource(const sockaddr_storage& from) const;

  UdpReceiverConfig config_;
  UniqueFd fd_;
  UniqueFd wake_fd_;  // eventfd for interrupt()
  uint16_t port_ = 0;
  int rcvbuf_granted_ = 0;
  sockaddr_storage allowed_{};
  bool filter_source_ = false;
  uint32_t last_ovfl_ = 0;  // the kernel's cumulative drop counter, as last seen

  // Preallocated per-batch storage: data buffers, iovecs, message headers, control buffers, results.
  std::vector<uint8_t> data_;
  std::vector<uint8_t> control_;
  size_t control_stride_ = 0;
  std::vector<struct iovec> iov_;
  std::vector<struct mmsghdr> msgs_;
  std::vector<sockaddr_storage> names_;
  std::vector<UdpDatagram> out_;
  UdpReceiverStats stats_;
};

// A connected UDP sender, optionally bound to a source address (e.g. 127.0.0.2 in tests).
class UdpSender {
 public:
  UdpSender(const std::string& dest_address, uint16_t dest_port, const std::string& source_address = "");

  bool send(std::span<const uint8_t> bytes);  // false (and counted) on failure, e.g. ENOBUFS
  // Sends several datagrams with sendmmsg; returns how many went out.
  size_t sendMany(std::span<const std::vector<uint8_t>> datagrams);

  uint64_t sent() const { return sent_; }
  uint64_t failed() const { return failed_; }
  int fd() const { return fd_.get(); }

 private:
  UniqueFd fd_;
  uint64_t sent_ = 0;
  uint64_t failed_ = 0;
};

// "127.0.0.1:9000" or "[::1]:9000" (for logs).
std::string formatAddress(const sockaddr_storage& a);

}  // namespace liwo
