// IMU datagram v1: CRC check value, encode/decode round trip, one test per decode error, ImuStream counting.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string_view>

#include "liwo/drivers/crc.hpp"
#include "liwo/drivers/imu_datagram.hpp"

namespace liwo {
namespace {

ImuDatagram sample(uint32_t seq, int64_t t_ns) {
  ImuDatagram d;
  d.seq = seq;
  d.t_ns = t_ns;
  d.gyro_radps = {0.01f * static_cast<float>(seq), -0.02f, 0.03f};
  d.acc_mps2 = {0.1f, -0.2f, 9.81f};
  d.status = imu_status::kNotCalibrated;
  return d;
}

std::span<const uint8_t> bytesOf(std::string_view s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

// Rewrites the CRC after a deliberate edit, so the test reaches the check after the CRC.
void fixCrc(std::vector<uint8_t>& b) {
  const uint32_t c = crc32c(std::span<const uint8_t>(b.data(), b.size() - 4));
  std::memcpy(b.data() + b.size() - 4, &c, 4);
}

ImuDecodeError decodeError(std::span<const uint8_t> b) {
  ImuDecodeError e = ImuDecodeError::None;
  EXPECT_FALSE(decodeImuDatagram(b, &e).has_value());
  return e;
}

TEST(Crc32c, CheckValueAndIncremental) {
  EXPECT_EQ(crc32c(bytesOf("123456789")), kCrc32cCheck);
  EXPECT_EQ(kCrc32cCheck, 0xE3069283u);
  EXPECT_EQ(crc32c({}), 0u);
  EXPECT_EQ(crc32cUpdate(crc32cUpdate(0, bytesOf("1234")), bytesOf("56789")), kCrc32cCheck);
  // 32 zero bytes: the iSCSI test vector of RFC 3720.
  const std::vector<uint8_t> zeros(32, 0);
  EXPECT_EQ(crc32c(zeros), 0x8A9136AAu);
}

TEST(ImuDatagram, LayoutIsAsDocumented) {
  const auto b = encodeImuDatagram(sample(0x01020304u, 0x1122334455667788));
  ASSERT_EQ(b.size(), kImuDatagramBytes);
  EXPECT_EQ(std::string_view(reinterpret_cast<const char*>(b.data()), 4), "LIWI");
  EXPECT_EQ(b[4], 1);                 // version
  EXPECT_EQ(b[5], 0);                 // reserved
  EXPECT_EQ(b[6] | (b[7] << 8), 52);  // length, little-endian
  EXPECT_EQ(b[8] | (b[9] << 8), imu_status::kNotCalibrated);
  EXPECT_EQ(b[12], 0x04);  // seq, little-endian
  EXPECT_EQ(b[15], 0x01);
  EXPECT_EQ(b[16], 0x88);  // t_ns, little-endian
  EXPECT_EQ(b[23], 0x11);
  float acc_z = 0.f;
  std::memcpy(&acc_z, b.data() + 44, 4);
  EXPECT_EQ(acc_z, 9.81f);
  uint32_t crc = 0;
  std::memcpy(&crc, b.data() + 48, 4);
  EXPECT_EQ(crc, crc32c(std::span<const uint8_t>(b.data(), 48)));
}

// The example of docs/protocols.md (also the fuzz seed valid_52), written by an independent Python encoder.
TEST(ImuDatagram, DocumentedExampleDecodesAndReencodesBitExact) {
  const std::vector<uint8_t> doc = {0x4c, 0x49, 0x57, 0x49, 0x01, 0x00, 0x34, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01,
                                    0x00, 0x00, 0x00, 0x40, 0x42, 0x0f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0a, 0xd7,
                                    0x23, 0x3c, 0x0a, 0xd7, 0xa3, 0xbc, 0x8f, 0xc2, 0xf5, 0x3c, 0xcd, 0xcc, 0xcc,
                                    0x3d, 0xcd, 0xcc, 0x4c, 0xbe, 0xc3, 0xf5, 0x1c, 0x41, 0xc2, 0x34, 0x48, 0xc4};
  const auto d = decodeImuDatagram(doc);
  ASSERT_TRUE(d.has_value());
  EXPECT_EQ(d->seq, 1u);
  EXPECT_EQ(d->t_ns, 1'000'000);
  EXPECT_EQ(d->gyro_radps, (std::array<float, 3>{0.01f, -0.02f, 0.03f}));
  EXPECT_EQ(d->acc_mps2, (std::array<float, 3>{0.1f, -0.2f, 9.81f}));
  EXPECT_EQ(d->status, 0u);
  EXPECT_FALSE(d->temp_degc.has_value());
  EXPECT_EQ(encodeImuDatagram(*d), doc);
}

TEST(ImuDatagram, RoundTripWithoutAndWithTemperature) {
  for (const bool with_temp : {false, true}) {
    ImuDatagram d = sample(4000000000u, -123456789012345);
    d.status = imu_status::kGyroSaturated | imu_status::kOverTemperature;
    if (with_temp) d.temp_degc = 41.5f;
    const auto b = encodeImuDatagram(d);
    EXPECT_EQ(b.size(), with_temp ? kImuDatagramBytesWithTemp : kImuDatagramBytes);
    ImuDecodeError e = ImuDecodeError::BadCrc;
    const auto r = decodeImuDatagram(b, &e);
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(e, ImuDecodeError::None);
    EXPECT_EQ(r->seq, d.seq);
    EXPECT_EQ(r->t_ns, d.t_ns);
    EXPECT_EQ(r->gyro_radps, d.gyro_radps);
    EXPECT_EQ(r->acc_mps2, d.acc_mps2);
    EXPECT_EQ(r->status, d.status);
    EXPECT_EQ(r->temp_degc, d.temp_degc);
  }
}

TEST(ImuDatagram, TooShort) {
  const auto b = encodeImuDatagram(sample(1, 1));
  EXPECT_EQ(decodeError({}), ImuDecodeError::TooShort);
  EXPECT_EQ(decodeError(std::span(b).first(7)), ImuDecodeError::TooShort);
  EXPECT_EQ(decodeError(std::span(b).first(51)), ImuDecodeError::TooShort);  // header fine, body truncated
}

TEST(ImuDatagram, BadMagic) {
  auto b = encodeImuDatagram(sample(1, 1));
  b[3] = 'X';
  EXPECT_EQ(decodeError(b), ImuDecodeError::BadMagic);
}

TEST(ImuDatagram, BadVersion) {
  auto b = encodeImuDatagram(sample(1, 1));
  b[4] = 2;
  fixCrc(b);
  EXPECT_EQ(decodeError(b), ImuDecodeError::BadVersion);
}

TEST(ImuDatagram, BadLength) {
  auto b = encodeImuDatagram(sample(1, 1));
  auto wrong_field = b;
  wrong_field[6] = 60;  // length field not one of the two v1 sizes
  EXPECT_EQ(decodeError(wrong_field), ImuDecodeError::BadLength);
  auto trailing = b;
  trailing.push_back(0);  // one datagram plus a stray byte
  EXPECT_EQ(decodeError(trailing), ImuDecodeError::BadLength);
}

TEST(ImuDatagram, BadCrcOnAnySingleBitFlip) {
  const auto good = encodeImuDatagram(sample(7, 7000));
  for (size_t byte = 8; byte < good.size(); ++byte) {  // past magic/version/length, which fail earlier
    auto b = good;
    b[byte] ^= 0x10;
    EXPECT_EQ(decodeError(b), ImuDecodeError::BadCrc) << "byte " << byte;
  }
}

TEST(ImuDatagram, NonFiniteRejected) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  ImuDatagram a = sample(1, 1);
  a.gyro_radps[1] = nan;
  ImuDatagram b = sample(1, 1);
  b.acc_mps2[2] = -inf;
  ImuDatagram c = sample(1, 1);
  c.temp_degc = nan;
  for (const auto& d : {a, b, c}) EXPECT_EQ(decodeError(encodeImuDatagram(d)), ImuDecodeError::NonFinite);
}

TEST(ImuStream, InOrderStreamConverts) {
  ImuStream s;
  for (uint32_t i = 0; i < 10; ++i) {
    const auto out = s.push(encodeImuDatagram(sample(i, 1000 + 10 * i)));
    ASSERT_TRUE(out.has_value());
    EXPECT_EQ(out->t_ns, 1000 + 10 * i);
    EXPECT_DOUBLE_EQ(out->acc_mps2.z(), static_cast<double>(9.81f));
    EXPECT_DOUBLE_EQ(out->gyro_radps.x(), static_cast<double>(0.01f * static_cast<float>(i)));
  }
  const auto& st = s.stats();
  EXPECT_EQ(st.received, 10u);
  EXPECT_EQ(st.accepted, 10u);
  EXPECT_EQ(st.gaps + st.lost + st.duplicates + st.reordered + st.time_backwards + st.malformed, 0u);
  ASSERT_TRUE(s.last().has_value());
  EXPECT_EQ(s.last()->status, imu_status::kNotCalibrated);
}

TEST(ImuStream, SampleToDatagramAndBack) {
  ImuSample in;
  in.t_ns = 123'456'789'000;
  in.gyro_radps = {0.5, -0.25, 0.125};  // exact in float
  in.acc_mps2 = {1.5, -2.0, 9.75};
  const ImuDatagram d = toImuDatagram(in, 42, imu_status::kAccSaturated);
  EXPECT_EQ(d.seq, 42u);
  EXPECT_EQ(d.status, imu_status::kAccSaturated);
  ImuStream s;
  const auto out = s.push(encodeImuDatagram(d));
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(out->t_ns, in.t_ns);
  EXPECT_EQ(out->gyro_radps, in.gyro_radps);
  EXPECT_EQ(out->acc_mps2, in.acc_mps2);
  EXPECT_EQ(s.last()->status, imu_status::kAccSaturated);
}

TEST(ImuStream, GapCountsLostSequenceNumbers) {
  ImuStream s;
  EXPECT_TRUE(s.push(sample(10, 100)));
  EXPECT_TRUE(s.push(sample(14, 140)));  // 11, 12, 13 missing
  EXPECT_TRUE(s.push(sample(15, 150)));
  EXPECT_TRUE(s.push(sample(17, 170)));  // 16 missing
  EXPECT_EQ(s.stats().gaps, 2u);
  EXPECT_EQ(s.stats().lost, 4u);
  EXPECT_EQ(s.stats().accepted, 4u);
}

TEST(ImuStream, DuplicatesDropped) {
  ImuStream s;
  EXPECT_TRUE(s.push(sample(1, 10)));
  EXPECT_TRUE(s.push(sample(2, 20)));
  EXPECT_FALSE(s.push(sample(2, 20)));  // the newest again
  EXPECT_TRUE(s.push(sample(3, 30)));
  EXPECT_FALSE(s.push(sample(1, 10)));  // an older one again
  EXPECT_EQ(s.stats().duplicates, 2u);
  EXPECT_EQ(s.stats().reordered, 0u);
  EXPECT_EQ(s.stats().accepted, 3u);
}

TEST(ImuStream, LateDatagramIsReorderNotLoss) {
  ImuStream s;
  EXPECT_TRUE(s.push(sample(1, 10)));
  EXPECT_TRUE(s.push(sample(3, 30)));
  EXPECT_EQ(s.stats().lost, 1u);
  EXPECT_FALSE(s.push(sample(2, 20)));  // arrives late: dropped, since time must increase
  EXPECT_EQ(s.stats().reordered, 1u);
  EXPECT_EQ(s.stats().lost, 0u);
  EXPECT_FALSE(s.push(sample(2, 20)));  // and once more: now a duplicate
  EXPECT_EQ(s.stats().duplicates, 1u);
  EXPECT_TRUE(s.push(sample(4, 40)));
  EXPECT_EQ(s.stats().gaps, 1u);
  EXPECT_EQ(s.stats().accepted, 3u);
}

TEST(ImuStream, TimeBackwardsDropped) {
  ImuStream s;
  EXPECT_TRUE(s.push(sample(1, 100)));
  EXPECT_FALSE(s.push(sample(2, 90)));   // newer seq, older time
  EXPECT_FALSE(s.push(sample(3, 100)));  // equal time is not progress either
  EXPECT_TRUE(s.push(sample(4, 110)));
  EXPECT_EQ(s.stats().time_backwards, 2u);
  EXPECT_EQ(s.stats().gaps, 0u);  // 2 and 3 were received, only dropped
  EXPECT_EQ(s.stats().accepted, 2u);
}

TEST(ImuStream, SequenceWrapAroundIsOrdinary) {
  ImuStream s;
  EXPECT_TRUE(s.push(sample(0xFFFFFFFEu, 1)));
  EXPECT_TRUE(s.push(sample(0xFFFFFFFFu, 2)));
  EXPECT_TRUE(s.push(sample(0u, 3)));
  EXPECT_TRUE(s.push(sample(2u, 4)));
  EXPECT_EQ(s.stats().gaps, 1u);
  EXPECT_EQ(s.stats().lost, 1u);
  EXPECT_EQ(s.stats().restarts, 0u);
}

TEST(ImuStream, SenderRestartResynchronises) {
  ImuStream s;
  for (uint32_t i = 500; i < 505; ++i) EXPECT_TRUE(s.push(sample(i, 1000 * i)));
  // Sender restarts: sequence back to 0 while its clock goes on.
  EXPECT_TRUE(s.push(sample(0, 600000)));
  EXPECT_TRUE(s.push(sample(1, 601000)));
  EXPECT_EQ(s.stats().restarts, 1u);
  EXPECT_EQ(s.stats().reordered + s.stats().duplicates + s.stats().too_old, 0u);
}

TEST(ImuStream, SensorClockResetResynchronisesAfterPersistentDrops) {
  ImuStream s;
  EXPECT_TRUE(s.push(sample(1, 1'000'000)));
  int accepted_after_reset = 0;
  for (uint32_t i = 2; i < 2 + 2 * ImuStream::kResyncAfter; ++i)
    if (s.push(sample(i, 10 * i))) ++accepted_after_reset;  // the clock restarted near zero
  EXPECT_EQ(s.stats().time_backwards, ImuStream::kResyncAfter);
  EXPECT_EQ(s.stats().restarts, 1u);
  EXPECT_EQ(accepted_after_reset, static_cast<int>(ImuStream::kResyncAfter) + 1);
}

TEST(ImuStream, MalformedAndNonFiniteCountedByKind) {
  ImuStream s;
  auto good = encodeImuDatagram(sample(1, 1));
  auto bad_crc = good;
  bad_crc[20] ^= 1;
  ImuDatagram nan = sample(2, 2);
  nan.acc_mps2[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(s.push(bytesOf("LIW")));
  EXPECT_FALSE(s.push(bad_crc));
  EXPECT_FALSE(s.push(encodeImuDatagram(nan)));
  EXPECT_FALSE(s.push(nan));  // a struct handed in directly obeys the same rule
  EXPECT_TRUE(s.push(good));
  const auto& st = s.stats();
  EXPECT_EQ(st.received, 5u);
  EXPECT_EQ(st.malformed, 4u);
  EXPECT_EQ(st.decodeErrors(ImuDecodeError::TooShort), 1u);
  EXPECT_EQ(st.decodeErrors(ImuDecodeError::BadCrc), 1u);
  EXPECT_EQ(st.decodeErrors(ImuDecodeError::NonFinite), 2u);
  EXPECT_EQ(st.accepted, 1u);
}

}  // namespace
}  // namespace liwo
