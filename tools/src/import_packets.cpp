// Point lists with per-point times -> Velodyne data packets on the sensor's firing grid (see import.hpp for
// what the round trip loses).
#include <algorithm>
#include <cmath>
#include <numbers>

#include "liwo/drivers/velodyne_encoder.hpp"
#include "liwo/tools/import.hpp"

namespace liwo::import {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr int64_t kUsPerHour = 3'600'000'000LL;

double wrap360(double deg) {
  deg = std::fmod(deg, 360.0);
  return deg < 0.0 ? deg + 360.0 : deg;
}
double wrap180(double deg) {
  deg = wrap360(deg);
  return deg > 180.0 ? deg - 360.0 : deg;
}
int64_t floorDiv(int64_t a, int64_t b) {
  return a / b - ((a % b != 0) && ((a < 0) != (b < 0)));
}

}  // namespace

PointPacketizer::PointPacketizer(velodyne::Model model, double rpm)
    : model_(model),
      deg_per_ns_(rpm * 360.0 / 60.0 * 1e-9),
      seq_ns_(velodyne::sequencePeriodNs(model)),
      per_packet_(velodyne::sequencesPerPacket(model)) {
  for (int l = 0; l < velodyne::lasersPerSequence(model); ++l)
    elevation_deg_[l] = velodyne::laserElevationDeg(model, l);
}

int PointPacketizer::nearestLaser(double elevation_deg) const {
  int best = 0;
  for (int l = 1; l < velodyne::lasersPerSequence(model_); ++l)
    if (std::abs(elevation_deg_[l] - elevation_deg) < std::abs(elevation_deg_[best] - elevation_deg)) best = l;
  return best;
}

void PointPacketizer::add(const std::vector<Point>& points,
                          const std::function<void(const EncodedPacket&)>& emit) {
  struct Prepared {
    double range_m, azimuth_deg;
    int64_t t_seq_ns;  // the point's time minus its laser's firing offset: when its firing sequence began
    int laser;
    uint8_t intensity;
  };
  const double res = velodyne::distanceResolutionM(model_);
  std::vector<Prepared> prepared;
  prepared.reserve(points.size());
  for (const Point& p : points) {
    ++stats_.points_in;
    const double x = p.x, y = p.y, z = p.z;
    const double r = std::sqrt(x * x + y * y + z * z);
    if (!std::isfinite(r) || r / res < 1.0 || r / res > 65535.0) {
      ++stats_.out_of_range;
      continue;
    }
    const int laser = nearestLaser(std::atan2(z, std::hypot(x, y)) * kRadToDeg);
    const double intensity = std::isfinite(p.intensity) ? std::clamp<double>(std::round(p.intensity), 0, 255) : 0;
    prepared.push_back({r, wrap360(std::atan2(-y, x) * kRadToDeg),
                        p.t_ns - velodyne::laserFiringOffsetNs(model_, laser), laser,
                        static_cast<uint8_t>(intensity)});
  }
  if (prepared.empty()) return;
  const int64_t t_min =
      std::min_element(prepared.begin(), prepared.end(), [](const Prepared& a, const Prepared& b) {
        return a.t_seq_ns < b.t_seq_ns;
      })->t_seq_ns;
  if (!started_) {  // sequence 0 starts on a whole microsecond at (or just before) the earliest point
    t0_ns_ = floorDiv(t_min, 1000) * 1000;
    started_ = true;
  }
  const int64_t first_open = next_packet_ * per_packet_;
  int64_t min_slot = INT64_MAX;
  for (const Prepared& q : prepared) {
    const double f = static_cast<double>(q.t_seq_ns - t0_ns_) / static_cast<double>(seq_ns_);
    const auto slot = static_cast<int64_t>(std::floor(f + 0.5));
    int64_t chosen = slot;
    if (slot < first_open) {
      ++stats_.late;
      continue;
    }
    auto taken = [&](int64_t k) {
      const auto it = open_.find(k);
      return it != open_.end() && it->second.range[q.laser] > 0.f;
    };
    if (taken(slot)) {
      const int64_t alt = f >= static_cast<double>(slot) ? slot + 1 : slot - 1;  // the other nearest firing
      if (alt < first_open || taken(alt)) {
        ++stats_.collisions;
        continue;
      }
      chosen = alt;
      ++stats_.moved;
    }
    Slot& s = open_[chosen];
    s.range[q.laser] = static_cast<float>(q.range_m);
    s.intensity[q.laser] = q.intensity;
    // The decoder puts laser l at (sequence azimuth + rate * firing offset + column offset): invert that.
    const double az_seq = q.azimuth_deg -
                          deg_per_ns_ * static_cast<double>(velodyne::laserFiringOffsetNs(model_, q.laser)) -
                          velodyne::laserAzimuthOffsetDeg(model_, q.laser);
    if (s.az_n == 0) s.az_ref = az_seq;
    s.az_sum += wrap180(az_seq - s.az_ref);
    ++s.az_n;
    ++stats_.points_encoded;
    min_slot = std::min(min_slot, chosen);
  }
  if (min_slot != INT64_MAX) flushBefore(min_slot, emit);
}

void PointPacketizer::flushBefore(int64_t slot, const std::function<void(const EncodedPacket&)>& emit) {
  const int64_t limit = floorDiv(slot, per_packet_);  // packets entirely before `slot`
  while (!open_.empty()) {
    const int64_t p = floorDiv(open_.begin()->first, per_packet_);
    if (p >= limit) break;
    emitPacket(p, emit);
  }
  next_packet_ = std::max(next_packet_, limit);
}

void PointPacketizer::finish(const std::function<void(const EncodedPacket&)>& emit) {
  while (!open_.empty()) emitPacket(floorDiv(open_.begin()->first, per_packet_), emit);
}

void PointPacketizer::emitPacket(int64_t packet, const std::function<void(const EncodedPacket&)>& emit) {
  const int64_t k0 = packet * per_packet_;
  // Sequence azimuths: measured where the packet has points, else extrapolated from the nearest measured one
  // at the nominal rotation rate (every emitted packet has at least one).
  std::vector<double> az(static_cast<std::size_t>(per_packet_), 0.0);
  std::vector<int> known;
  for (int j = 0; j < per_packet_; ++j) {
    const auto it = open_.find(k0 + j);
    if (it == open_.end()) continue;
    az[j] = it->second.az_ref + it->second.az_sum / it->second.az_n;
    known.push_back(j);
  }
  for (int j = 0; j < per_packet_; ++j) {
    if (open_.count(k0 + j)) continue;
    const int near = *std::min_element(known.begin(), known.end(),
                                       [j](int a, int b) { return std::abs(a - j) < std::abs(b - j); });
    az[j] = az[near] + deg_per_ns_ * static_cast<double>(seq_ns_ * (j - near));
  }
  const int64_t t_first_ns = t0_ns_ + k0 * seq_ns_;
  const auto stamp_us = static_cast<uint32_t>(((t_first_ns + 500) / 1000) % kUsPerHour);
  velodyne::PacketEncoder encoder(model_, velodyne::ReturnMode::Strongest);
  EncodedPacket out;
  out.capture_t_ns = t_first_ns + per_packet_ * seq_ns_;
  for (int j = 0; j < per_packet_; ++j) {
    velodyne::FiringSequence fs;
    fs.azimuth_deg = wrap360(az[j]);
    const auto it = open_.find(k0 + j);
    if (it != open_.end()) {
      fs.range_m = it->second.range;
      fs.intensity = it->second.intensity;
      open_.erase(it);
    }
    encoder.add(fs, stamp_us, out.bytes);
  }
  ++stats_.packets;
  next_packet_ = packet + 1;
  emit(out);
}

double medianRateHz(const std::vector<int64_t>& t_ns, double fallback_hz) {
  std::vector<int64_t> dt;
  for (std::size_t i = 1; i < t_ns.size(); ++i)
    if (t_ns[i] > t_ns[i - 1]) dt.push_back(t_ns[i] - t_ns[i - 1]);
  if (dt.empty()) return fallback_hz;
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  return 1e9 / static_cast<double>(dt[dt.size() / 2]);
}

}  // namespace liwo::import
