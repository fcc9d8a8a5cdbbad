#include "liwo/drivers/velodyne_position.hpp"

#include "liwo/drivers/velodyne_calibration.hpp"

namespace liwo::velodyne {

std::optional<PositionPacket> parsePositionPacket(std::span<const uint8_t> payload) {
  if (payload.size() != static_cast<size_t>(kPositionPacketBytes)) return std::nullopt;
  PositionPacket out;
  const uint8_t* p = payload.data();
  out.timestamp_us = static_cast<uint32_t>(p[198]) | (static_cast<uint32_t>(p[199]) << 8) |
                     (static_cast<uint32_t>(p[200]) << 16) | (static_cast<uint32_t>(p[201]) << 24);
  out.pps = p[202] <= 3 ? static_cast<PpsStatus>(p[202]) : PpsStatus::Unknown;
  // The sentence is printable ASCII up to the first zero / CR / LF.
  size_t n = 0;
  const size_t max_n = payload.size() - 206;
  while (n < max_n && p[206 + n] >= 0x20 && p[206 + n] < 0x7F) ++n;
  out.nmea = std::string_view(reinterpret_cast<const char*>(p + 206), n);
  nmea::Error err = nmea::Error::None;
  out.rmc = nmea::parseRmc(out.nmea, &err);
  out.nmea_error = err;
  out.timestamp_valid = out.timestamp_us < 3'600'000'000u;
  if (!out.timestamp_valid) out.rmc.reset();
  return out;
}

}  // namespace liwo::velodyne
