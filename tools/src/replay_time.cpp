// Sensor-time rewriting of Velodyne data packets and IMU datagrams.
#include "liwo/tools/replay_time.hpp"

#include <cmath>
#include <cstring>

#include "liwo/drivers/crc.hpp"
#include "liwo/drivers/imu_datagram.hpp"

namespace liwo::replay {
namespace {

uint32_t getU32(std::span<const uint8_t> b, size_t at) {
  return static_cast<uint32_t>(b[at]) | static_cast<uint32_t>(b[at + 1]) << 8 |
         static_cast<uint32_t>(b[at + 2]) << 16 | static_cast<uint32_t>(b[at + 3]) << 24;
}
void putU32(std::span<uint8_t> b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}
void putI64(std::span<uint8_t> b, size_t at, int64_t v) {
  const auto u = static_cast<uint64_t>(v);
  for (int i = 0; i < 8; ++i) b[at + i] = static_cast<uint8_t>(u >> (8 * i));
}
int64_t floorDiv(int64_t a, int64_t b) {
  const int64_t q = a / b;
  return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

constexpr size_t kImuSeqOffset = 12;
constexpr size_t kImuTimeOffset = 16;

}  // namespace

int64_t TimeMap::apply(int64_t t_ns) const {
  const int64_t rel = t_ns + shift_ns - origin_ns;
  const int64_t scaled = rate == 1.0 ? rel : static_cast<int64_t>(std::llround(static_cast<double>(rel) / rate));
  return origin_ns + scaled + offset_ns;
}

bool isVelodyneDataPacket(std::span<const uint8_t> bytes) {
  return bytes.size() == kVelodyneDataBytes && bytes[0] == 0xFF && bytes[1] == 0xEE;
}

uint32_t velodyneStampUs(std::span<const uint8_t> packet) {
  return getU32(packet, kVelodyneStampOffset);
}

void setVelodyneStampUs(std::span<uint8_t> packet, uint32_t us) {
  putU32(packet, kVelodyneStampOffset, us);
}

int64_t resolvePastHour(uint32_t us_past_hour, int64_t reference_ns) {
  const int64_t hour_start = floorDiv(reference_ns, kHourNs) * kHourNs;
  int64_t t = hour_start + static_cast<int64_t>(us_past_hour) * 1000;
  if (t - reference_ns > kHourNs / 2) t -= kHourNs;
  if (reference_ns - t > kHourNs / 2) t += kHourNs;
  return t;
}

uint32_t pastHourUs(int64_t t_ns) {
  const int64_t us = floorDiv(t_ns, 1000);
  return static_cast<uint32_t>(us - floorDiv(us, kHourUs) * kHourUs);
}

bool rewriteVelodyneStamp(std::span<uint8_t> packet, int64_t reference_ns, const TimeMap& map) {
  if (!isVelodyneDataPacket(packet)) return false;
  const int64_t t = resolvePastHour(velodyneStampUs(packet), reference_ns);
  setVelodyneStampUs(packet, pastHourUs(map.apply(t)));
  return true;
}

std::optional<int64_t> imuTimeNs(std::span<const uint8_t> datagram) {
  const auto d = decodeImuDatagram(datagram);
  if (!d) return std::nullopt;
  return d->t_ns;
}

void refreshImuCrc(std::span<uint8_t> datagram) {
  if (datagram.size() < 8) return;
  const size_t len = static_cast<size_t>(datagram[6]) | static_cast<size_t>(datagram[7]) << 8;
  if (len < 8 || len > datagram.size()) return;
  putU32(datagram, len - 4, crc32c(datagram.first(len - 4)));
}

bool rewriteImuDatagram(std::span<uint8_t> datagram, const TimeMap& map, uint32_t seq_shift) {
  const auto d = decodeImuDatagram(datagram);
  if (!d) return false;
  putI64(datagram, kImuTimeOffset, map.apply(d->t_ns));
  putU32(datagram, kImuSeqOffset, d->seq + seq_shift);  // wraps mod 2^32 like the sender's counter
  refreshImuCrc(datagram);
  return true;
}

}  // namespace liwo::replay
