#pragma once
// SocketCAN raw socket on one interface: kernel id filters, kernel receive timestamps, CAN FD, error frames
// (bus-off, controller problems, restarts) and automatic reconnection when the interface goes down and up.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "liwo/drivers/can_frame.hpp"

namespace liwo {

struct CanIdFilter {
  uint32_t id = 0;
  uint32_t mask = 0;  // 0: exact id match (all 11 or 29 bits)
  bool extended = false;
};

struct SocketCanConfig {
  std::string iface = "can0";
  std::vector<CanIdFilter> filters;  // kernel-side; empty: every data frame
  bool fd = true;                    // CAN_RAW_FD_FRAMES: receive and send CAN FD frames
  bool error_frames = true;          // subscribe to every CAN_ERR_* class
  bool receive_own = false;          // CAN_RAW_RECV_OWN_MSGS: see our own sent frames
  int rcvbuf_bytes = 0;              // SO_RCVBUF(FORCE); 0: the kernel default (about 200 classic frames)
  int64_t reconnect_interval_ns = 200'000'000;
};

// Counters since open (a reconnect keeps them).
struct SocketCanStats {
  int64_t frames_rx = 0, fd_frames_rx = 0, frames_tx = 0;
  int64_t error_frames = 0, bus_off = 0, controller_problems = 0, restarted = 0;
  int64_t tx_timeouts = 0, lost_arbitration = 0, protocol_violations = 0, transceiver_errors = 0, no_ack = 0,
          bus_errors = 0;
  int64_t send_failures = 0, read_errors = 0, truncated = 0, missing_timestamps = 0;
  int64_t disconnects = 0, reconnects = 0, reconnect_attempts = 0;
  int64_t rx_dropped = 0;  // frames the kernel dropped for us (receive buffer full; SO_RXQ_OVFL, SO_MEMINFO when drained), all sockets
};

enum class CanReadStatus { Frame, ErrorFrame, Timeout, Disconnected, Error };

// Opening failed. code() is the errno (EAFNOSUPPORT: the kernel has no CAN; ENODEV: no such interface).
class SocketCanError : public std::runtime_error {
 public:
  SocketCanError(int code, const std::string& what) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

// What an error frame (CanFrame::error) reports, per linux/can/error.h.
struct CanErrorReport {
  bool tx_timeout = false, lost_arbitration = false, controller = false, protocol = false, transceiver = false,
       no_ack = false, bus_off = false, bus_error = false, restarted = false;
  uint8_t controller_detail = 0;                   // data[1]: CAN_ERR_CRTL_* (warning/passive/overflow/active)
  uint8_t tx_error_count = 0, rx_error_count = 0;  // data[6], data[7]
  std::string text;                                // e.g. "bus-off; controller: rx-passive"
};
CanErrorReport describeCanError(const CanFrame& f);

// Smallest valid CAN FD payload length (0..8, 12, 16, 20, 24, 32, 48, 64) holding len bytes.
uint8_t canFdPaddedLength(uint8_t len);

class SocketCan {
 public:
  // Opens and binds; throws SocketCanError with a message that names the interface and the remedy.
  explicit SocketCan(SocketCanConfig config);
  ~SocketCan();
  SocketCan(SocketCan&& o) noexcept;
  SocketCan& operator=(SocketCan&& o) noexcept;
  SocketCan(const SocketCan&) = delete;
  SocketCan& operator=(const SocketCan&) = delete;

  // Waits up to timeout_ms for one frame. Frame/ErrorFrame fill `out` (t_ns: kernel CLOCK_REALTIME stamp).
  // Disconnected: the interface is down or gone; later calls reopen it every reconnect_interval_ns.
  CanReadStatus read(CanFrame& out, int timeout_ms);
  // Sends one frame (FD lengths are padded to the next valid one); false if it was not queued.
  bool send(const CanFrame& f);
  bool connected() const { return fd_ >= 0; }
  int fd() const { return fd_; }  // for an external poll loop; -1 while disconnected
  const SocketCanStats& stats() const { return stats_; }
  const SocketCanConfig& config() const { return config_; }
  const std::string& lastError() const { return last_error_; }

 private:
  int openSocket(std::string* why, int* err) const;  // a configured, bound socket or -1
  void disconnect(int err);
  bool tryReconnect();
  SocketCanConfig config_;
  int fd_ = -1;
  int64_t next_reconnect_ns_ = 0;
  uint32_t rxq_ovfl_seen_ = 0;  // the current socket's SO_RXQ_OVFL count already in stats_.rx_dropped
  SocketCanStats stats_;
  std::string last_error_;
};

}  // namespace liwo
