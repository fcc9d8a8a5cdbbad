#pragma once
// Velodyne position packet (UDP port 8308, 512 bytes): the sensor's time past the hour, PPS lock state and the
// NMEA sentence it last received from the GPS.
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

#include "liwo/drivers/nmea.hpp"

namespace liwo::velodyne {

enum class PpsStatus : uint8_t { Absent = 0, Synchronizing = 1, Locked = 2, Error = 3, Unknown = 255 };

struct PositionPacket {
  uint32_t timestamp_us = 0;  // microseconds past the hour
  // false when timestamp_us is an hour or more: the packet is corrupt, and its fix (rmc) is not trusted either.
  bool timestamp_valid = true;
  PpsStatus pps = PpsStatus::Unknown;
  std::string_view nmea;            // view into the packet bytes, without padding / CR LF
  std::optional<nmea::RmcFix> rmc;  // parsed when the sentence is a valid RMC
  nmea::Error nmea_error = nmea::Error::None;
};

// nullopt when the payload is not 512 bytes. `nmea` points into `payload`.
std::optional<PositionPacket> parsePositionPacket(std::span<const uint8_t> payload);

}  // namespace liwo::velodyne
