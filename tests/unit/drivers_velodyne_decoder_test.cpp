// Packet decoder: decode(encode(x)) == x within quantisation for every model and return mode, per-point firing
// times, azimuth interpolation, REP-103 axes, time-of-hour resolution and rejection of malformed packets.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"

namespace {

using namespace liwo::velodyne;
using Packet = std::array<uint8_t, 1206>;
constexpr Model kModels[] = {Model::VLP16, Model::VLP32C, Model::HDL32E};
constexpr int64_t kHourNs = 3'600'000'000'000;

double wrap360(double d) {
  d = std::fmod(d, 360.0);
  return d < 0 ? d + 360.0 : d;
}
double angleDiff(double a, double b) {
  return std::remainder(a - b, 360.0);
}

// One firing as the encoder got it.
struct Firing {
  double azimuth_deg;
  int64_t t_offset_ns;  // from the packet's first firing
  FiringSequence last, strongest;
};

// Firings of one packet for a sensor turning at deg_per_s from az0, with random ranges (some zero).
std::vector<Firing> makeFirings(Model m, ReturnMode mode, double az0, double deg_per_s, std::mt19937& rng) {
  const int n = firingsPerPacket(m, mode);
  std::uniform_real_distribution<float> range(0.3f, 60.f);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<Firing> out;
  for (int f = 0; f < n; ++f) {
    Firing fi;
    fi.t_offset_ns = f * sequencePeriodNs(m);
    fi.azimuth_deg = wrap360(az0 + deg_per_s * static_cast<double>(fi.t_offset_ns) * 1e-9);
    fi.last.azimuth_deg = fi.strongest.azimuth_deg = fi.azimuth_deg;
    for (int l = 0; l < 32; ++l) {
      const int kind = byte(rng) % 8;
      fi.last.range_m[l] = kind == 0 ? 0.f : range(rng);
      fi.last.intensity[l] = static_cast<uint8_t>(byte(rng));
      // Dual: half the lasers see a second, different return.
      fi.strongest.range_m[l] = kind < 4 ? fi.last.range_m[l] : range(rng);
      fi.strongest.intensity[l] = kind < 4 ? fi.last.intensity[l] : static_cast<uint8_t>(byte(rng));
    }
    out.push_back(fi);
  }
  return out;
}

Packet encode(Model m, ReturnMode mode, const std::vector<Firing>& firings, uint32_t ts_us) {
  PacketEncoder enc(m, mode);
  Packet p{};
  int done = 0;
  for (const auto& f : firings) {
    if (mode == ReturnMode::Dual) {
      done += enc.add(f.last, ts_us, p);
      done += enc.add(f.strongest, ts_us, p);
    } else {
      done += enc.add(mode == ReturnMode::Last ? f.last : f.strongest, ts_us, p);
    }
  }
  EXPECT_EQ(done, 1);
  return p;
}

struct RoundTripCase {
  Model model;
  ReturnMode mode;
};

class RoundTrip : public ::testing::TestWithParam<RoundTripCase> {};

TEST_P(RoundTrip, DecodeOfEncodeIsIdentityWithinQuantisation) {
  const auto [m, mode] = GetParam();
  std::mt19937 rng(7);
  const double deg_per_s = 3600.0;  // 600 rpm
  const double az0 = 359.3;         // wraps through 0 inside the packet
  const auto firings = makeFirings(m, mode, az0, deg_per_s, rng);
  const uint32_t ts_us = 1'234'567'890;
  const Packet pkt = encode(m, mode, firings, ts_us);
  EXPECT_EQ(pkt[1204], returnModeByte(mode));
  EXPECT_EQ(pkt[1205], productId(m));

  DecoderConfig cfg;
  cfg.model = m;
  PacketDecoder dec(cfg);
  std::vector<liwo::Point> pts;
  std::vector<PointInfo> infos;
  const int64_t hour_base = 490'000 * kHourNs;  // some hour in 2025
  const auto summary = dec.decode(pkt, hour_base + 1'234'567'890'000 + 300'000, pts, &infos);
  ASSERT_TRUE(summary.has_value());
  ASSERT_EQ(pts.size(), infos.size());
  EXPECT_EQ(summary->t_first_ns, hour_base + 1'234'567'890'000);
  EXPECT_EQ(summary->mode, mode);
  EXPECT_EQ(summary->firings, static_cast<int>(firings.size()));

  const double res = distanceResolutionM(m);
  size_t expected = 0;
  for (const auto& f : firings)
    for (int l = 0; l < lasersPerSequence(m); ++l) {
      const FiringSequence& a = mode == ReturnMode::Last ? f.last : f.strongest;
      if (mode == ReturnMode::Dual) {
        const bool same = std::lround(f.last.range_m[l] / res) == std::lround(f.strongest.range_m[l] / res);
        expected += (f.last.range_m[l] > 0) + (!same && f.strongest.range_m[l] > 0);
      } else {
        expected += a.range_m[l] > 0;
      }
    }
  EXPECT_EQ(pts.size(), expected);
  EXPECT_EQ(dec.stats().points, expected);

  for (size_t i = 0; i < pts.size(); ++i) {
    const auto& p = pts[i];
    const auto& info = infos[i];
    const Firing& f = firings.at(info.firing);
    const int l = info.laser;
    const FiringSequence& src =
        info.ret == ReturnTag::Strongest || mode == ReturnMode::Strongest ? f.strongest : f.last;
    const double r = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    EXPECT_NEAR(r, src.range_m[l], res / 2 + 1e-5) << "laser " << l;
    EXPECT_EQ(p.intensity, static_cast<float>(src.intensity[l]));
    EXPECT_NEAR(std::asin(p.z / r) * 180 / M_PI, laserElevationDeg(m, l), 1e-3);
    EXPECT_EQ(p.ring, laserRing(m, l));
    // Exact firing time: packet time + sequence + laser offset.
    EXPECT_EQ(p.t_ns, summary->t_first_ns + f.t_offset_ns + laserFiringOffsetNs(m, l));
    // Azimuth: Velodyne's clockwise azimuth is minus the REP-103 yaw.
    const double az = wrap360(-std::atan2(p.y, p.x) * 180 / M_PI);
    const double expected_az =
        f.azimuth_deg + deg_per_s * laserFiringOffsetNs(m, l) * 1e-9 + laserAzimuthOffsetDeg(m, l);
    EXPECT_NEAR(angleDiff(az, expected_az), 0.0, 0.012) << "laser " << l << " firing " << int(info.firing);
    EXPECT_NEAR(angleDiff(info.sequence_azimuth_deg, f.azimuth_deg), 0.0, 0.012);
    if (mode != ReturnMode::Dual) {
      EXPECT_EQ(info.ret, ReturnTag::Single);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllModelsAndModes, RoundTrip,
                         ::testing::Values(RoundTripCase{Model::VLP16, ReturnMode::Strongest},
                                           RoundTripCase{Model::VLP16, ReturnMode::Last},
                                           RoundTripCase{Model::VLP16, ReturnMode::Dual},
                                           RoundTripCase{Model::VLP32C, ReturnMode::Strongest},
                                           RoundTripCase{Model::VLP32C, ReturnMode::Dual},
                                           RoundTripCase{Model::HDL32E, ReturnMode::Strongest},
                                           RoundTripCase{Model::HDL32E, ReturnMode::Last},
                                           RoundTripCase{Model::HDL32E, ReturnMode::Dual}));

// A single return straight ahead / to the right lands on +x / -y (REP-103; the sensor turns clockwise).
TEST(VelodyneDecoder, Rep103Axes) {
  for (double az : {0.0, 90.0, 180.0, 270.0}) {
    PacketEncoder enc(Model::HDL32E);
    Packet p{};
    for (int s = 0; s < 12; ++s) {
      FiringSequence seq;
      seq.azimuth_deg = az;                // a standing sensor: no interpolation
      if (s == 0) seq.range_m[15] = 10.f;  // HDL-32E laser 15 is the 0 deg one
      enc.add(seq, 0, p);
    }
    PacketDecoder dec({.model = Model::HDL32E});
    std::vector<liwo::Point> pts;
    ASSERT_TRUE(dec.decode(p, 0, pts));
    ASSERT_EQ(pts.size(), 1u);
    const double a = az * M_PI / 180;
    EXPECT_NEAR(pts[0].x, 10 * std::cos(a), 1e-4) << az;
    EXPECT_NEAR(pts[0].y, -10 * std::sin(a), 1e-4) << az;
    EXPECT_NEAR(pts[0].z, 0, 1e-6);
  }
}

TEST(VelodyneDecoder, DualSelectionAndTags) {
  std::mt19937 rng(3);
  const auto firings = makeFirings(Model::VLP16, ReturnMode::Dual, 10.0, 3600.0, rng);
  const Packet pkt = encode(Model::VLP16, ReturnMode::Dual, firings, 0);
  size_t n[3] = {};
  for (ReturnSelect sel : {ReturnSelect::All, ReturnSelect::Last, ReturnSelect::Strongest}) {
    PacketDecoder dec({.model = Model::VLP16, .returns = sel});
    std::vector<liwo::Point> pts;
    std::vector<PointInfo> infos;
    ASSERT_TRUE(dec.decode(pkt, 0, pts, &infos));
    n[static_cast<int>(sel)] = pts.size();
    for (const auto& info : infos) {
      if (sel == ReturnSelect::Last) {
        EXPECT_NE(info.ret, ReturnTag::Strongest);
      }
      if (sel == ReturnSelect::Strongest) {
        EXPECT_NE(info.ret, ReturnTag::Last);
      }
      EXPECT_NE(info.ret, ReturnTag::Single);
    }
  }
  size_t last = 0, strongest = 0, both = 0;
  for (const auto& f : firings)
    for (int l = 0; l < 16; ++l) {
      const bool same = std::lround(f.last.range_m[l] / 0.002) == std::lround(f.strongest.range_m[l] / 0.002);
      if (same) {
        both += f.last.range_m[l] > 0;
      } else {
        last += f.last.range_m[l] > 0;
        strongest += f.strongest.range_m[l] > 0;
      }
    }
  ASSERT_GT(both, 0u);
  ASSERT_GT(last, 0u);
  EXPECT_EQ(n[0], both + last + strongest);
  EXPECT_EQ(n[1], both + last);
  EXPECT_EQ(n[2], both + strongest);
}

TEST(VelodyneDecoder, VlpSecondSequenceAzimuthIsInterpolated) {
  // VLP-16 blocks carry one azimuth for two sequences: the second sits half way to the next block.
  PacketEncoder enc(Model::VLP16);
  Packet p{};
  for (int s = 0; s < 24; ++s) {
    FiringSequence seq;
    seq.azimuth_deg = 100.0 + 0.4 * (s / 2);  // 0.4 deg per block
    seq.range_m.fill(5.f);
    enc.add(seq, 0, p);
  }
  PacketDecoder dec({.model = Model::VLP16});
  std::vector<liwo::Point> pts;
  std::vector<PointInfo> infos;
  ASSERT_TRUE(dec.decode(p, 0, pts, &infos));
  ASSERT_EQ(pts.size(), 24u * 16);
  for (const auto& info : infos) EXPECT_NEAR(info.sequence_azimuth_deg, 100.0 + 0.2 * info.firing, 1e-3);
  // The last block has no successor: its rate comes from the previous blocks.
  EXPECT_NEAR(infos.back().sequence_azimuth_deg, 100.0 + 0.2 * 23, 1e-3);
}

TEST(VelodyneDecoder, ZeroRangeAndRangeLimitsDropPoints) {
  PacketEncoder enc(Model::HDL32E);
  Packet p{};
  for (int s = 0; s < 12; ++s) {
    FiringSequence seq;
    seq.azimuth_deg = s * 0.2;
    for (int l = 0; l < 32; ++l)
      seq.range_m[l] = l % 4 == 0 ? 0.f : (l % 4 == 1 ? 0.5f : (l % 4 == 2 ? 20.f : 90.f));
    enc.add(seq, 0, p);
  }
  {
    PacketDecoder dec({.model = Model::HDL32E});
    std::vector<liwo::Point> pts;
    ASSERT_TRUE(dec.decode(p, 0, pts));
    EXPECT_EQ(pts.size(), 12u * 24);
    EXPECT_EQ(dec.stats().no_return, 12u * 8);
  }
  {
    PacketDecoder dec({.model = Model::HDL32E, .min_range_m = 1.f, .max_range_m = 50.f});
    std::vector<liwo::Point> pts;
    ASSERT_TRUE(dec.decode(p, 0, pts));
    EXPECT_EQ(pts.size(), 12u * 8);
    EXPECT_EQ(dec.stats().out_of_range, 12u * 16);
  }
}

TEST(VelodyneDecoder, RejectsMalformedPacketsAndCountsThem) {
  std::mt19937 rng(1);
  const Packet good = encode(Model::VLP16, ReturnMode::Strongest,
                             makeFirings(Model::VLP16, ReturnMode::Strongest, 0, 3600, rng), 0);
  PacketDecoder dec({.model = Model::VLP16});
  std::vector<liwo::Point> pts;
  EXPECT_FALSE(dec.decode(std::span(good.data(), 1205), 0, pts));
  EXPECT_FALSE(dec.decode(std::span<const uint8_t>(), 0, pts));
  Packet bad = good;
  bad[1205] = productId(Model::HDL32E);
  EXPECT_FALSE(dec.decode(bad, 0, pts));
  bad[1205] = 0x99;
  EXPECT_FALSE(dec.decode(bad, 0, pts));
  bad = good;
  bad[1204] = 0x3A;
  EXPECT_FALSE(dec.decode(bad, 0, pts));
  bad = good;
  bad[5 * 100] = 0x00;  // block 5 flag
  EXPECT_FALSE(dec.decode(bad, 0, pts));
  bad = good;
  bad[7 * 100 + 2] = 0xFF;  // azimuth 0xFFxx >= 36000
  bad[7 * 100 + 3] = 0xFF;
  EXPECT_FALSE(dec.decode(bad, 0, pts));
  EXPECT_TRUE(pts.empty());
  EXPECT_EQ(dec.stats().bad_size, 2u);
  EXPECT_EQ(dec.stats().wrong_model, 2u);
  EXPECT_EQ(dec.stats().bad_return_mode, 1u);
  EXPECT_EQ(dec.stats().bad_block, 2u);
  EXPECT_EQ(dec.stats().packets, 0u);
  EXPECT_TRUE(dec.decode(good, 0, pts));
  EXPECT_EQ(dec.stats().packets, 1u);
}

TEST(VelodyneDecoder, DoesNotAllocateWithCapacity) {
  std::mt19937 rng(2);
  const Packet pkt =
      encode(Model::VLP16, ReturnMode::Dual, makeFirings(Model::VLP16, ReturnMode::Dual, 0, 3600, rng), 0);
  PacketDecoder dec({.model = Model::VLP16});
  std::vector<liwo::Point> pts;
  std::vector<PointInfo> infos;
  pts.reserve(384);
  infos.reserve(384);
  const auto* data = pts.data();
  const auto* info_data = infos.data();
  for (int i = 0; i < 100; ++i) {
    pts.clear();
    infos.clear();
    ASSERT_TRUE(dec.decode(pkt, 0, pts, &infos));
    ASSERT_GT(pts.size(), 0u);
    ASSERT_EQ(pts.data(), data);
    ASSERT_EQ(infos.data(), info_data);
    ASSERT_EQ(pts.capacity(), 384u);
  }
}

TEST(VelodyneDecoder, TopOfHourResolution) {
  const int64_t h = 100 * kHourNs;
  EXPECT_EQ(resolveTopOfHour(1'000'000, h + 1'000'000'000), h + 1'000'000'000);
  // Packet stamped just before the hour, host clock just after: previous hour.
  EXPECT_EQ(resolveTopOfHour(3'599'999'000, h + 2'000'000), h - 1'000'000);
  // Packet stamped just after the hour, host slightly behind: next hour.
  EXPECT_EQ(resolveTopOfHour(500, h - 1'000'000), h + 500'000);
  EXPECT_EQ(resolveTopOfHour(0, -1), 0);
}

TEST(VelodyneDecoder, TimestampsAcrossHourRollover) {
  std::mt19937 rng(4);
  const auto firings = makeFirings(Model::VLP16, ReturnMode::Strongest, 0, 3600, rng);
  const Packet before = encode(Model::VLP16, ReturnMode::Strongest, firings, 3'599'999'000);
  const Packet after = encode(Model::VLP16, ReturnMode::Strongest, firings, 327);
  PacketDecoder dec({.model = Model::VLP16});
  std::vector<liwo::Point> pts;
  const int64_t h = 7 * kHourNs;
  const auto a = dec.decode(before, h - 200'000, pts);  // received 0.8 ms later, still before the hour
  // Later packets ignore the host time (the previous packet is the reference), even if it is far off.
  const auto b = dec.decode(after, 0, pts);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->t_first_ns, h - 1'000'000);
  EXPECT_EQ(b->t_first_ns, h + 327'000);

  PacketDecoder host({.model = Model::VLP16, .time_source = TimeSource::HostReceive});
  const auto c = host.decode(after, 5'000'000'000, pts);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->t_first_ns, 5'000'000'000 - packetDurationNs(Model::VLP16, ReturnMode::Strongest));
  // Without any reference the time is the time past the hour.
  PacketDecoder none({.model = Model::VLP16});
  EXPECT_EQ(none.decode(after, 0, pts)->t_first_ns, 327'000);
}

TEST(VelodyneDecoder, FieldOfViewJumpInsidePacketIsTimedByRotation) {
  // Like a VLP-32C with a limited field of view: blocks 0-5 end at 90 deg, blocks 6-11 restart at 270 deg.
  PacketEncoder enc(Model::VLP32C);
  Packet p{};
  for (int s = 0; s < 12; ++s) {
    FiringSequence seq;
    seq.azimuth_deg = s < 6 ? 89.0 + 0.2 * s : 270.0 + 0.2 * (s - 6);
    seq.range_m.fill(3.f);
    enc.add(seq, 0, p);
  }
  PacketDecoder dec({.model = Model::VLP32C});
  std::vector<liwo::Point> pts;
  std::vector<PointInfo> infos;
  const auto s = dec.decode(p, 0, pts, &infos);
  ASSERT_TRUE(s);
  EXPECT_EQ(dec.stats().azimuth_jumps, 1u);
  // 0.2 deg per 55.296 us: the 179 deg jump (beyond one block step) takes about 49.4 ms.
  const double expected_ns = 6 * 55296.0 + (270.0 - 90.0) / 0.2 * 55296.0;
  int64_t t6 = -1;
  for (size_t i = 0; i < pts.size(); ++i)
    if (infos[i].firing == 6 && infos[i].laser == 0) t6 = pts[i].t_ns - s->t_first_ns;
  EXPECT_NEAR(static_cast<double>(t6), expected_ns, 2e5);
  EXPECT_GT(s->t_last_ns - s->t_first_ns, 40'000'000);
}

TEST(VelodyneDecoder, SmallStepBackInsidePacketIsNotTimedAsAWholeTurn) {
  // A seam of re-encoded data: block 6 is 0.3 deg behind block 5. Timed as a field-of-view skip it would be
  // 359.7 deg (about 100 ms) later; it is the next block, one block period later.
  PacketEncoder enc(Model::VLP16);
  Packet p{};
  for (int s = 0; s < 24; ++s) {
    FiringSequence seq;
    seq.azimuth_deg = 10.0 + 0.2 * s - (s >= 12 ? 1.1 : 0.0);
    seq.range_m.fill(3.f);
    enc.add(seq, 0, p);
  }
  PacketDecoder dec({.model = Model::VLP16});
  std::vector<liwo::Point> pts;
  std::vector<PointInfo> infos;
  const auto s = dec.decode(p, 0, pts, &infos);
  ASSERT_TRUE(s);
  EXPECT_EQ(dec.stats().azimuth_jumps, 0u);
  EXPECT_EQ(dec.stats().azimuth_steps_back, 1u);
  EXPECT_EQ(s->t_last_ns - s->t_first_ns, 23 * sequencePeriodNs(Model::VLP16));
  for (size_t i = 1; i < pts.size(); ++i) EXPECT_GE(pts[i].t_ns, pts[i - 1].t_ns) << i;
}

}  // namespace
