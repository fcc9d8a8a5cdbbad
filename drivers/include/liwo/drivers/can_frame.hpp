#pragma once
// One CAN or CAN FD frame as it travels between candump files, SocketCAN and the DBC codec.
#include <array>
#include <cstdint>

namespace liwo {

struct CanFrame {
  int64_t t_ns = 0;  // receive time (kernel stamp for SocketCAN, log time for candump)
  uint32_t id = 0;   // 11- or 29-bit identifier without flag bits; for error frames the CAN_ERR_* class bits
  bool extended = false, fd = false, rtr = false, error = false;
  uint8_t fd_flags = 0;  // CAN FD flags nibble as candump writes it (0x1 BRS, 0x2 ESI); 0 for classic frames
  uint8_t len = 0;       // payload bytes in data (<= 8 classic, <= 64 FD); for RTR the requested length
  std::array<uint8_t, 64> data{};
};

inline constexpr uint32_t kCanSffMask = 0x7FFu;
inline constexpr uint32_t kCanEffMask = 0x1FFFFFFFu;

}  // namespace liwo
