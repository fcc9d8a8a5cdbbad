#pragma once
// The inverse of the decoder, for the simulator and round-trip tests: firing sequences -> 1206-byte data packets,
// and a timestamp plus NMEA sentence -> 512-byte position packet.
#include <array>
#include <cstdint>
#include <string_view>

#include "liwo/drivers/velodyne_calibration.hpp"

namespace liwo::velodyne {

// One firing sequence: the block azimuth (deg, Velodyne's clockwise sense, no per-laser offset) and the range and
// intensity of every laser in firing order (only the first 16 are used on a VLP-16). Range <= 0 or beyond the
// 16-bit field (131 m; 262 m on a VLP-32C) is encoded as "no return".
struct FiringSequence {
  double azimuth_deg = 0.0;
  std::array<float, 32> range_m{};
  std::array<uint8_t, 32> intensity{};
};

// Packs firing sequences into data packets; emits a packet when full. Single-return modes: one add() per firing
// (24 per VLP-16 packet, 12 otherwise). Dual mode: two add() calls per firing, first its last return, then its
// strongest return with the same azimuth (24 calls per packet on every model). On a VLP-16 the second sequence of
// a block only contributes ranges; its azimuth is implied by the block's.
class PacketEncoder {
 public:
  explicit PacketEncoder(Model model, ReturnMode mode = ReturnMode::Strongest);

  // Returns true and fills `packet` when this sequence completed a packet. The packet carries the
  // packet_timestamp_us (microseconds past the hour of its first firing) passed with its first sequence.
  bool add(const FiringSequence& sequence, uint32_t packet_timestamp_us, std::array<uint8_t, 1206>& packet);

  // Calls still needed to complete the current packet.
  int pending() const { return calls_per_packet_ - count_; }

 private:
  Model model_;
  ReturnMode mode_;
  int calls_per_packet_;
  int count_ = 0;
  uint32_t timestamp_us_ = 0;
  std::array<uint8_t, 1206> buffer_{};
};

// 512-byte position packet: timestamp at byte 198, PPS status at 202 (2 = locked), NMEA sentence from 206
// (truncated to the space available, zero padded).
std::array<uint8_t, 512> encodePositionPacket(uint32_t timestamp_us, std::string_view nmea_sentence,
                                              uint8_t pps_status = 2);

}  // namespace liwo::velodyne
