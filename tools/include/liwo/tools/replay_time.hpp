#pragma once
// Sensor-time rewriting for replays at a rate other than 1 and across loops: the Velodyne data packet's
// microseconds past the hour and the IMU datagram's t_ns (with its CRC) move together, so every sensor keeps
// the same clock as the others.
#include <cstdint>
#include <optional>
#include <span>

namespace liwo::replay {

inline constexpr int64_t kHourUs = 3'600'000'000LL;
inline constexpr int64_t kHourNs = kHourUs * 1000;
inline constexpr size_t kVelodyneDataBytes = 1206;
inline constexpr size_t kVelodyneStampOffset = 1200;  // u32 LE, microseconds past the hour of the first firing

// t' = origin + (t + shift - origin) / rate: sensor time advances at wall speed when replayed at `rate`, and
// loop k is shifted by k recording periods (shift_ns).
struct TimeMap {
  int64_t origin_ns = 0;
  double rate = 1.0;
  int64_t shift_ns = 0;
  int64_t offset_ns = 0;  // added after scaling (clock-jump faults)
  bool identity() const { return rate == 1.0 && shift_ns == 0 && offset_ns == 0; }
  int64_t apply(int64_t t_ns) const;
};

// A Velodyne data packet: 1206 bytes and the first block's 0xFFEE flag.
bool isVelodyneDataPacket(std::span<const uint8_t> bytes);
uint32_t velodyneStampUs(std::span<const uint8_t> packet);
void setVelodyneStampUs(std::span<uint8_t> packet, uint32_t us);
// The absolute time (ns since the epoch) of `us_past_hour` in the hour nearest to reference_ns.
int64_t resolvePastHour(uint32_t us_past_hour, int64_t reference_ns);
// Microseconds past the hour of an absolute time (floor, also for negative times).
uint32_t pastHourUs(int64_t t_ns);
// Rewrites a data packet's stamp through `map`, resolving the hour against reference_ns (its record time).
// False (and untouched) if it is not a data packet.
bool rewriteVelodyneStamp(std::span<uint8_t> packet, int64_t reference_ns, const TimeMap& map);

// IMU datagram fields patched in place (layout: docs/protocols.md) and the CRC-32C recomputed. Only a datagram
// that decodes as valid v1 is touched; false otherwise.
bool rewriteImuDatagram(std::span<uint8_t> datagram, const TimeMap& map, uint32_t seq_shift = 0);
std::optional<int64_t> imuTimeNs(std::span<const uint8_t> datagram);  // t_ns of a valid datagram
void refreshImuCrc(std::span<uint8_t> datagram);  // recomputes the CRC of a datagram with a sane length field

}  // namespace liwo::replay
