// Position packets and the NMEA RMC parser: checksum validation, field parsing, hemispheres, bad input.
#include <gtest/gtest.h>

#include <string>

#include "liwo/drivers/nmea.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"
#include "liwo/drivers/velodyne_position.hpp"

namespace {

using namespace liwo;

// The sentence of a real position packet (btlad/ScanParser capture).
constexpr const char* kReal = "$GPRMC,081721.00,A,4950.1438294,N,02400.7076132,E,0.226,281.5,200521,0.0,E,A*3D";

std::string withChecksum(const std::string& body) {
  uint8_t x = 0;
  for (char c : body) x ^= static_cast<uint8_t>(c);
  char hex[4];
  std::snprintf(hex, sizeof hex, "%02X", x);
  return "$" + body + "*" + hex;
}

TEST(Nmea, ChecksumValidation) {
  EXPECT_TRUE(nmea::checksumValid(kReal));
  EXPECT_TRUE(nmea::checksumValid(std::string(kReal) + "\r\n"));
  std::string bad = kReal;
  bad[10] = '9';  // change a digit, keep the checksum
  EXPECT_FALSE(nmea::checksumValid(bad));
  EXPECT_FALSE(nmea::checksumValid("$GPRMC,1*"));
  EXPECT_FALSE(nmea::checksumValid("GPRMC,081721.00*3D"));
  EXPECT_FALSE(nmea::checksumValid(""));
  EXPECT_FALSE(nmea::checksumValid("$*zz"));
  // Lower-case hex digits are accepted.
  std::string lower = withChecksum("GPRMC,000000,V,,,,,,,010100,,");
  for (auto& c : lower)
    if (c >= 'A' && c <= 'F' && &c > &lower[lower.size() - 3]) c = static_cast<char>(c - 'A' + 'a');
  EXPECT_TRUE(nmea::checksumValid(lower)) << lower;
}

TEST(Nmea, ParsesRealSentence) {
  nmea::Error err{};
  const auto fix = nmea::parseRmc(kReal, &err);
  ASSERT_TRUE(fix.has_value()) << static_cast<int>(err);
  EXPECT_EQ(err, nmea::Error::None);
  EXPECT_TRUE(fix->valid);
  EXPECT_EQ(fix->hour, 8);
  EXPECT_EQ(fix->minute, 17);
  EXPECT_DOUBLE_EQ(fix->second, 21.0);
  EXPECT_EQ(fix->day, 20);
  EXPECT_EQ(fix->month, 5);
  EXPECT_EQ(fix->year, 2021);
  EXPECT_NEAR(fix->latitude_deg, 49.835730490, 1e-9);
  EXPECT_NEAR(fix->longitude_deg, 24.011793553, 1e-9);
  EXPECT_NEAR(fix->speed_mps, 0.226 * 1852.0 / 3600.0, 1e-12);
  EXPECT_DOUBLE_EQ(fix->course_deg, 281.5);
  // 2021-05-20T08:17:21Z = 1621498641 s since the epoch.
  EXPECT_EQ(fix->utc_ns, 1'621'498'641'000'000'000);
}

TEST(Nmea, HemispheresTalkersAndVoidFixes) {
  const auto sw = nmea::parseRmc(withChecksum("GNRMC,235959.50,A,3352.1280,S,15112.5520,W,10.0,90.0,311299,,"));
  ASSERT_TRUE(sw.has_value());
  EXPECT_NEAR(sw->latitude_deg, -(33 + 52.128 / 60), 1e-9);
  EXPECT_NEAR(sw->longitude_deg, -(151 + 12.552 / 60), 1e-9);
  EXPECT_DOUBLE_EQ(sw->second, 59.5);
  EXPECT_EQ(sw->year, 2099);
  const auto v = nmea::parseRmc(withChecksum("GPRMC,120000,V,,,,,,,010124,,,N"));
  ASSERT_TRUE(v.has_value());
  EXPECT_FALSE(v->valid);
  EXPECT_EQ(v->latitude_deg, 0.0);
  EXPECT_EQ(v->utc_ns, 1'704'110'400'000'000'000);  // 2024-01-01T12:00:00Z
}

TEST(Nmea, RejectsBadSentences) {
  auto reject = [](const std::string& s, nmea::Error want) {
    nmea::Error err = nmea::Error::None;
    EXPECT_FALSE(nmea::parseRmc(s, &err).has_value()) << s;
    EXPECT_EQ(err, want) << s;
  };
  reject("GPRMC,081721.00,A", nmea::Error::NoDollar);
  reject("$GPRMC,081721.00,A,4950.1,N,02400.7,E,0,0,200521,,", nmea::Error::NoChecksum);
  std::string bad = kReal;
  bad.back() = 'E';
  reject(bad, nmea::Error::BadChecksum);
  reject(withChecksum("GPGGA,081721.00,4950.1438,N,02400.7076,E,1,08,0.9,545.4,M,46.9,M,,"), nmea::Error::NotRmc);
  reject(withChecksum("GPRMC,081721.00,A"), nmea::Error::NotRmc);
  reject(withChecksum("GPRMC,251721.00,A,4950.1,N,02400.7,E,0,0,200521,,"), nmea::Error::BadField);  // hour 25
  reject(withChecksum("GPRMC,081721.00,X,4950.1,N,02400.7,E,0,0,200521,,"), nmea::Error::BadField);
  reject(withChecksum("GPRMC,081721.00,A,4970.1,N,02400.7,E,0,0,200521,,"), nmea::Error::BadField);  // 70 min
  reject(withChecksum("GPRMC,081721.00,A,4950.1,Q,02400.7,E,0,0,200521,,"), nmea::Error::BadField);
  reject(withChecksum("GPRMC,081721.00,A,4950.1,N,02400.7,E,fast,0,200521,,"), nmea::Error::BadField);
  reject(withChecksum("GPRMC,081721.00,A,4950.1,N,02400.7,E,0,0,201321,,"), nmea::Error::BadField);  // month 13
  reject(withChecksum("GPRMC,0817,A,4950.1,N,02400.7,E,0,0,200521,,"), nmea::Error::BadField);
  // Out of range (found by position_fuzz: 811 degrees of longitude were accepted).
  reject(withChecksum("GPRMC,220000.00,A,4807.038,N,81131.000,E,022.4,084.4,230394,,"), nmea::Error::BadField);
  reject(withChecksum("GPRMC,220000.00,A,9107.038,N,01131.000,E,022.4,084.4,230394,,"), nmea::Error::BadField);
}

TEST(VelodynePosition, EncodeParseRoundTrip) {
  const auto pkt = velodyne::encodePositionPacket(1'041'277'229, std::string(kReal) + "\r\n");
  EXPECT_EQ(pkt.size(), 512u);
  const auto pos = velodyne::parsePositionPacket(pkt);
  ASSERT_TRUE(pos.has_value());
  EXPECT_EQ(pos->timestamp_us, 1'041'277'229u);
  EXPECT_EQ(pos->pps, velodyne::PpsStatus::Locked);
  EXPECT_EQ(pos->nmea, kReal);
  ASSERT_TRUE(pos->rmc.has_value());
  EXPECT_EQ(pos->rmc->minute, 17);
}

TEST(VelodynePosition, TimestampOfAnHourOrMoreMarksTheFixUntrusted) {
  // Found by position_fuzz: microseconds past the hour can only be < 3.6e9; beyond, the packet is corrupt.
  // The parsed view points into the packet bytes: keep them alive.
  const auto ok_bytes = velodyne::encodePositionPacket(3'599'999'999, kReal);
  const auto ok = velodyne::parsePositionPacket(ok_bytes);
  ASSERT_TRUE(ok.has_value());
  EXPECT_TRUE(ok->timestamp_valid);
  EXPECT_TRUE(ok->rmc.has_value());
  const auto bad_bytes = velodyne::encodePositionPacket(3'600'000'000u, kReal);
  const auto bad = velodyne::parsePositionPacket(bad_bytes);
  ASSERT_TRUE(bad.has_value());
  EXPECT_FALSE(bad->timestamp_valid);
  EXPECT_FALSE(bad->rmc.has_value());
  EXPECT_EQ(bad->nmea, kReal);  // the sentence stays visible for diagnostics
}

TEST(VelodynePosition, BadPacketsAreSafe) {
  std::array<uint8_t, 511> small{};
  EXPECT_FALSE(velodyne::parsePositionPacket(small).has_value());
  std::array<uint8_t, 512> empty{};
  const auto pos = velodyne::parsePositionPacket(empty);
  ASSERT_TRUE(pos.has_value());
  EXPECT_TRUE(pos->nmea.empty());
  EXPECT_FALSE(pos->rmc.has_value());
  EXPECT_EQ(pos->nmea_error, nmea::Error::NoDollar);
  EXPECT_EQ(pos->pps, velodyne::PpsStatus::Absent);
  // A sentence filling the packet to the end without a terminator stays inside the buffer.
  std::array<uint8_t, 512> full{};
  full.fill('A');
  full[202] = 9;
  const auto f = velodyne::parsePositionPacket(full);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->nmea.size(), 512u - 206);
  EXPECT_EQ(f->pps, velodyne::PpsStatus::Unknown);
  // An over-long sentence is truncated by the encoder, leaving a terminating zero.
  const auto longer = velodyne::encodePositionPacket(0, std::string(400, '$'));
  EXPECT_EQ(longer[511], 0);
  EXPECT_EQ(velodyne::parsePositionPacket(longer)->nmea.size(), 512u - 206 - 1);
}

}  // namespace
