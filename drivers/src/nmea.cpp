#include "liwo/drivers/nmea.hpp"

#include <array>
#include <charconv>

namespace liwo::nmea {
namespace {

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

std::string_view trimEnd(std::string_view s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == '\n' || s.back() == '\0' || s.back() == ' '))
    s.remove_suffix(1);
  return s;
}

bool toDouble(std::string_view s, double& v) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool toInt(std::string_view s, int& v) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// ddmm.mmmm (or dddmm.mmmm) -> degrees, at most max_deg (90 latitude, 180 longitude).
bool toDegrees(std::string_view s, int degree_digits, double max_deg, double& deg) {
  if (s.size() < static_cast<size_t>(degree_digits + 2)) return false;
  int d = 0;
  double minutes = 0.0;
  if (!toInt(s.substr(0, degree_digits), d) || !toDouble(s.substr(degree_digits), minutes)) return false;
  if (d < 0 || minutes < 0.0 || minutes >= 60.0) return false;
  deg = d + minutes / 60.0;
  return deg <= max_deg;
}

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's civil-from-days inverse).
int64_t daysFromCivil(int y, int m, int d) {
  y -= m <= 2;
  const int era = (y >= 0 ? y : y - 399) / 400;
  const int yoe = y - era * 400;
  const int doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const int doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return static_cast<int64_t>(era) * 146097 + doe - 719468;
}

std::optional<RmcFix> fail(Error* error, Error e) {
  if (error) *error = e;
  return std::nullopt;
}

}  // namespace

bool checksumValid(std::string_view sentence) {
  sentence = trimEnd(sentence);
  if (sentence.size() < 4 || sentence.front() != '$') return false;
  const size_t star = sentence.rfind('*');
  if (star == std::string_view::npos || star + 3 != sentence.size()) return false;
  uint8_t x = 0;
  for (size_t i = 1; i < star; ++i) x ^= static_cast<uint8_t>(sentence[i]);
  const int hi = hexValue(sentence[star + 1]), lo = hexValue(sentence[star + 2]);
  return hi >= 0 && lo >= 0 && x == static_cast<uint8_t>(hi * 16 + lo);
}

std::optional<RmcFix> parseRmc(std::string_view sentence, Error* error) {
  if (error) *error = Error::None;
  sentence = trimEnd(sentence);
  if (sentence.empty() || sentence.front() != '$') return fail(error, Error::NoDollar);
  const size_t star = sentence.rfind('*');
  if (star == std::string_view::npos || star + 3 != sentence.size()) return fail(error, Error::NoChecksum);
  if (!checksumValid(sentence)) return fail(error, Error::BadChecksum);

  std::array<std::string_view, 16> f{};
  size_t n = 0;
  std::string_view body = sentence.substr(1, star - 1);
  while (n < f.size()) {
    const size_t comma = body.find(',');
    f[n++] = body.substr(0, comma);
    if (comma == std::string_view::npos) break;
    body.remove_prefix(comma + 1);
  }
  // Talker id (GP, GN, GL, ...) then RMC; at least 10 data fields follow.
  if (f[0].size() != 5 || f[0].substr(2) != "RMC" || n < 10) return fail(error, Error::NotRmc);

  RmcFix fix;
  const std::string_view time = f[1];
  if (time.size() < 6 || !toInt(time.substr(0, 2), fix.hour) || !toInt(time.substr(2, 2), fix.minute) ||
      !toDouble(time.substr(4), fix.second) || fix.hour > 23 || fix.minute > 59 || fix.second < 0.0 ||
      fix.second >= 61.0)
    return fail(error, Error::BadField);
  if (f[2] != "A" && f[2] != "V") return fail(error, Error::BadField);
  fix.valid = f[2] == "A";
  if (!f[3].empty() || !f[5].empty()) {
    if (!toDegrees(f[3], 2, 90.0, fix.latitude_deg) || !toDegrees(f[5], 3, 180.0, fix.longitude_deg))
      return fail(error, Error::BadField);
    if (f[4] == "S")
      fix.latitude_deg = -fix.latitude_deg;
    else if (f[4] != "N")
      return fail(error, Error::BadField);
    if (f[6] == "W")
      fix.longitude_deg = -fix.longitude_deg;
    else if (f[6] != "E")
      return fail(error, Error::BadField);
  }
  double knots = 0.0;
  if (!f[7].empty() && !toDouble(f[7], knots)) return fail(error, Error::BadField);
  fix.speed_mps = knots * 1852.0 / 3600.0;
  if (!f[8].empty() && !toDouble(f[8], fix.course_deg)) return fail(error, Error::BadField);
  const std::string_view date = f[9];
  if (!date.empty()) {
    int yy = 0;
    if (date.size() != 6 || !toInt(date.substr(0, 2), fix.day) || !toInt(date.substr(2, 2), fix.month) ||
        !toInt(date.substr(4, 2), yy) || fix.day < 1 || fix.day > 31 || fix.month < 1 || fix.month > 12)
      return fail(error, Error::BadField);
    fix.year = 2000 + yy;
    const int64_t days = daysFromCivil(fix.year, fix.month, fix.day);
    const double sec_of_day = fix.hour * 3600.0 + fix.minute * 60.0 + fix.second;
    fix.utc_ns = days * 86'400'000'000'000 + static_cast<int64_t>(sec_of_day * 1e9 + 0.5);
  }
  return fix;
}

}  // namespace liwo::nmea
