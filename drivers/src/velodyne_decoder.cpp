#include "liwo/drivers/velodyne_decoder.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>

namespace liwo::velodyne {
namespace {

constexpr int64_t kHourNs = 3'600'000'000'000;
constexpr int64_t kMaxTimeNs = int64_t{1} << 62;
constexpr int kBlockBytes = 100;
constexpr int kTimestampOffset = 1200;
constexpr int kReturnModeOffset = 1204;
constexpr int kProductOffset = 1205;
constexpr float kMaxBlockGapDeg = 5.f;  // more than this between neighbouring blocks is not rotation
constexpr float kMinBackwardStepDeg = 355.f;  // a "gap" this large is a small step backwards

uint16_t le16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}
uint32_t le32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) | (static_cast<uint32_t>(p[2]) << 16) |
         (static_cast<uint32_t>(p[3]) << 24);
}

constexpr int kTableSteps = 36000;  // 0.01 deg per entry
struct TrigTable {
  std::array<float, kTableSteps + 1> sin_v{};
  std::array<float, kTableSteps + 1> cos_v{};
  TrigTable() {
    for (int i = 0; i <= kTableSteps; ++i) {
      const double rad = i * (std::numbers::pi / 18000.0);
      sin_v[i] = static_cast<float>(std::sin(rad));
      cos_v[i] = static_cast<float>(std::cos(rad));
    }
  }
};
const TrigTable& trigTable() {
  static const TrigTable table;
  return table;
}

float wrap360(float deg) {
  deg = std::fmod(deg, 360.f);
  return deg < 0.f ? deg + 360.f : deg;
}

}  // namespace

void sinCosDeg(float deg, float& s, float& c) {
  const TrigTable& t = trigTable();
  // Decoded azimuths are within a few degrees of [0, 360): avoid fmod on the hot path.
  if (deg < 0.f)
    deg += 360.f;
  else if (deg >= 360.f)
    deg -= 360.f;
  if (!(deg >= 0.f && deg < 360.f)) deg = wrap360(deg);
  const float steps = deg * 100.f;
  int i = static_cast<int>(steps);
  if (i >= kTableSteps) i = kTableSteps - 1;
  const float f = steps - static_cast<float>(i);
  s = t.sin_v[i] + f * (t.sin_v[i + 1] - t.sin_v[i]);
  c = t.cos_v[i] + f * (t.cos_v[i + 1] - t.cos_v[i]);
}

int64_t resolveTopOfHour(uint32_t timestamp_us, int64_t reference_ns) {
  reference_ns = std::clamp<int64_t>(reference_ns, -kMaxTimeNs, kMaxTimeNs);
  const int64_t past_hour_ns = static_cast<int64_t>(timestamp_us % 3'600'000'000u) * 1000;
  int64_t hour_start = (reference_ns / kHourNs) * kHourNs;
  if (reference_ns < 0 && hour_start != reference_ns) hour_start -= kHourNs;  // floor for negative times
  int64_t t = hour_start + past_hour_ns;
  if (t - reference_ns > kHourNs / 2) t -= kHourNs;
  if (reference_ns - t > kHourNs / 2) t += kHourNs;
  return t;
}

PacketDecoder::PacketDecoder(const DecoderConfig& config) : config_(config) {
  (void)trigTable();  // build the table now, not on the first packet
  for (int l = 0; l < lasersPerSequence(config.model); ++l) {
    const double w = laserElevationDeg(config.model, l) * std::numbers::pi / 180.0;
    cos_elevation_[l] = static_cast<float>(std::cos(w));
    sin_elevation_[l] = static_cast<float>(std::sin(w));
    azimuth_offset_deg_[l] = static_cast<float>(laserAzimuthOffsetDeg(config.model, l));
    firing_offset_ns_[l] = laserFiringOffsetNs(config.model, l);
    ring_[l] = static_cast<uint16_t>(laserRing(config.model, l));
  }
}

int64_t PacketDecoder::absoluteTimeNs(uint32_t timestamp_us, int64_t host_t_ns, int64_t duration_ns) {
  // Host times outside [0, 2^62] (year 2116) are garbage; clamping keeps all later time arithmetic in range.
  host_t_ns = std::clamp<int64_t>(host_t_ns, 0, kMaxTimeNs);
  if (config_.time_source == TimeSource::HostReceive) return host_t_ns - duration_ns;
  int64_t t = 0;
  if (have_prev_) {
    t = resolveTopOfHour(timestamp_us, prev_t_ns_);  // continuity across the hour rollover
  } else if (host_t_ns > 0) {
    t = resolveTopOfHour(timestamp_us, host_t_ns);
  } else {
    t = static_cast<int64_t>(timestamp_us % 3'600'000'000u) * 1000;  // no reference: time past the hour
  }
  have_prev_ = true;
  prev_t_ns_ = t;
  return t;
}

std::optional<PacketSummary> PacketDecoder::decode(std::span<const uint8_t> packet, int64_t host_t_ns,
                                                   std::vector<Point>& points, std::vector<PointInfo>* infos) {
  if (packet.size() != static_cast<size_t>(kPacketBytes)) {
    ++stats_.bad_size;
    return std::nullopt;
  }
  const uint8_t* p = packet.data();
  const auto mode = returnModeFromByte(p[kReturnModeOffset]);
  if (!mode) {
    ++stats_.bad_return_mode;
    return std::nullopt;
  }
  const auto model = modelFromProductId(p[kProductOffset]);
  if (!model || *model != config_.model) {
    ++stats_.wrong_model;
    return std::nullopt;
  }
  std::array<float, kBlocksPerPacket> block_az{};
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    const uint8_t* block = p + b * kBlockBytes;
    const uint16_t az = le16(block + 2);
    if (le16(block) != kBlockFlag || az >= 36000) {
      ++stats_.bad_block;
      return std::nullopt;
    }
    block_az[b] = static_cast<float>(az) * 0.01f;
  }

  const Model m = config_.model;
  const bool dual = *mode == ReturnMode::Dual;
  const int blocks_per_group = dual ? 2 : 1;  // dual: a block pair holds both returns of the same firings
  const int groups = kBlocksPerPacket / blocks_per_group;
  const int seq_per_block = sequencesPerBlock(m);
  const int lasers = lasersPerSequence(m);
  const int64_t seq_ns = sequencePeriodNs(m);
  const int64_t group_ns = seq_ns * seq_per_block;

  // Azimuth advance of each group from its neighbours. A jump between neighbouring groups is not rotation: the
  // sensor skipped azimuths (field-of-view limit) and the later blocks fired after the sensor turned that far.
  std::array<float, kBlocksPerPacket> gap_deg{};
  std::array<bool, kBlocksPerPacket> gap_ok{};
  float gap_sum = 0.f;
  int gap_n = 0;
  for (int g = 0; g + 1 < groups; ++g) {
    gap_deg[g] = wrap360(block_az[(g + 1) * blocks_per_group] - block_az[g * blocks_per_group]);
    gap_ok[g] = gap_deg[g] <= kMaxBlockGapDeg;
    if (gap_ok[g]) gap_sum += gap_deg[g], ++gap_n;
  }
  const float mean_gap = gap_n > 0 ? gap_sum / static_cast<float>(gap_n) : 0.f;
  std::array<int64_t, kBlocksPerPacket> group_t_ns{};  // from the packet's first firing
  for (int g = 1; g < groups; ++g) {
    group_t_ns[g] = group_t_ns[g - 1] + group_ns;
    // A step backwards (seen as nearly a full turn) is azimuth noise at a seam of the data, not a skip: timing it
    // by the rotation would move the rest of the packet a whole rotation later.
    if (!gap_ok[g - 1] && mean_gap > 0.f && gap_deg[g - 1] < kMinBackwardStepDeg) {
      ++stats_.azimuth_jumps;
      group_t_ns[g] += static_cast<int64_t>((gap_deg[g - 1] - mean_gap) / mean_gap * static_cast<float>(group_ns));
    } else if (!gap_ok[g - 1]) {
      ++stats_.azimuth_steps_back;
    }
  }
  for (int g = 0; g < groups; ++g)
    if (g + 1 == groups || !gap_ok[g]) gap_deg[g] = mean_gap;

  const uint32_t timestamp_us = le32(p + kTimestampOffset);
  const int firings = groups * seq_per_block;
  const int64_t t0 = absoluteTimeNs(timestamp_us, host_t_ns, group_t_ns[groups - 1] + group_ns);
  const float res = static_cast<float>(distanceResolutionM(m));
  const float min_r = config_.min_range_m;
  const float max_r = config_.max_range_m > 0.f ? config_.max_range_m : 1e9f;

  uint8_t firing = 0;
  auto emit = [&](float r, uint8_t intensity, int laser, float az_seq, float az_point, int64_t t, ReturnTag tag) {
    if (r < min_r || r > max_r) {
      ++stats_.out_of_range;
      return;
    }
    float s = 0.f, c = 0.f;
    sinCosDeg(az_point, s, c);
    const float xy = r * cos_elevation_[laser];
    Point pt;
    pt.x = xy * c;
    pt.y = -xy * s;
    pt.z = r * sin_elevation_[laser];
    pt.intensity = static_cast<float>(intensity);
    pt.t_ns = t;
    pt.ring = ring_[laser];
    points.push_back(pt);
    if (infos) infos->push_back({az_seq, static_cast<uint8_t>(laser), firing, tag});
    ++stats_.points;
  };

  for (int g = 0; g < groups; ++g) {
    const uint8_t* first = p + g * blocks_per_group * kBlockBytes + 4;
    const uint8_t* second = dual ? first + kBlockBytes : nullptr;  // dual: first block last, second strongest
    const float az0 = block_az[g * blocks_per_group];
    const float deg_per_ns = gap_deg[g] / static_cast<float>(group_ns);
    for (int j = 0; j < seq_per_block; ++j) {
      firing = static_cast<uint8_t>(g * seq_per_block + j);
      const int64_t seq_off_ns = j * seq_ns;
      const float az_seq = wrap360(az0 + deg_per_ns * static_cast<float>(seq_off_ns));
      const int64_t t_seq = t0 + group_t_ns[g] + j * seq_ns;
      for (int l = 0; l < lasers; ++l) {
        const int ch = j * lasers + l;
        const float az_point =
            az0 + deg_per_ns * static_cast<float>(seq_off_ns + firing_offset_ns_[l]) + azimuth_offset_deg_[l];
        const int64_t t = t_seq + firing_offset_ns_[l];
        const uint8_t* a = first + 3 * ch;
        const uint16_t d_a = le16(a);
        if (!dual) {
          if (d_a == 0) {
            ++stats_.no_return;
            continue;
          }
          emit(d_a * res, a[2], l, az_seq, az_point, t, ReturnTag::Single);
          continue;
        }
        const uint8_t* b = second + 3 * ch;
        const uint16_t d_b = le16(b);
        const bool same = d_a == d_b;  // one return reported twice (intensity may differ by a count)
        if (config_.returns != ReturnSelect::Strongest) {
          if (d_a == 0)
            ++stats_.no_return;
          else
            emit(d_a * res, a[2], l, az_seq, az_point, t, same ? ReturnTag::Both : ReturnTag::Last);
        }
        if (config_.returns == ReturnSelect::Last || (same && config_.returns == ReturnSelect::All)) continue;
        if (d_b == 0)
          ++stats_.no_return;
        else
          emit(d_b * res, b[2], l, az_seq, az_point, t, same ? ReturnTag::Both : ReturnTag::Strongest);
      }
    }
  }
  ++stats_.packets;
  PacketSummary s;
  s.t_first_ns = t0;
  s.t_last_ns = t0 + group_t_ns[groups - 1] + (seq_per_block - 1) * seq_ns;
  s.azimuth_first_deg = block_az[0];
  s.azimuth_last_deg = wrap360(block_az[(groups - 1) * blocks_per_group] +
                               gap_deg[groups - 1] * static_cast<float>(seq_per_block - 1) / seq_per_block);
  s.timestamp_us = timestamp_us;
  s.mode = *mode;
  s.firings = firings;
  return s;
}

}  // namespace liwo::velodyne
