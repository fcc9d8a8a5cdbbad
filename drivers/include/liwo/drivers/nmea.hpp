#pragma once
// NMEA 0183 RMC sentences ($GPRMC, $GNRMC, ...) as the Velodyne position packet forwards them from the GPS.
#include <cstdint>
#include <optional>
#include <string_view>

namespace liwo::nmea {

enum class Error { None, NoDollar, NoChecksum, BadChecksum, NotRmc, BadField };

// XOR of the characters between '$' and '*'; the sentence must carry it as two hex digits after '*'.
bool checksumValid(std::string_view sentence);

struct RmcFix {
  bool valid = false;  // status 'A' (active) vs 'V' (void)
  int hour = 0, minute = 0;
  double second = 0.0;
  int day = 0, month = 0, year = 0;  // year with century (2000 + yy)
  double latitude_deg = 0.0;         // north positive
  double longitude_deg = 0.0;        // east positive
  double speed_mps = 0.0;
  double course_deg = 0.0;
  int64_t utc_ns = 0;  // time and date as ns since the Unix epoch (0 when the date is empty)
};

// Parses an RMC sentence (with or without trailing CR/LF). Returns nullopt and sets *error on failure.
std::optional<RmcFix> parseRmc(std::string_view sentence, Error* error = nullptr);

}  // namespace liwo::nmea
