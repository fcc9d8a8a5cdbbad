#pragma once
// Velodyne data packet (UDP port 2368, 1206 bytes) -> points in the sensor frame, each with its own firing time.
// Frame: REP-103 (x forward, y left, z up); from the manual's spherical data (range r, elevation w, azimuth a
// measured clockwise seen from above, a = 0 straight ahead): x = r cos(w) cos(a), y = -r cos(w) sin(a),
// z = r sin(w). Zero range means "no return" and is dropped. decode() only appends to the caller's vectors, so
// it does not allocate when they have capacity.
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "liwo/core/types.hpp"
#include "liwo/drivers/velodyne_calibration.hpp"

namespace liwo::velodyne {

// Which return a point is: Single (strongest/last mode), or in dual mode Last, Strongest, or Both when the two
// returns of a firing have the same range (emitted once).
enum class ReturnTag : uint8_t { Single, Last, Strongest, Both };
enum class ReturnSelect { All, Last, Strongest };  // in dual mode, keep both returns or only one of them
enum class TimeSource {
  SensorTopOfHour,  // packet's microseconds past the hour, placed in the hour nearest the reference time
  HostReceive,      // the host receive time given to decode() is the end of the packet's firings
};

// Extra per-point data, parallel to the points (optional).
struct PointInfo {
  float sequence_azimuth_deg = 0.f;  // azimuth of the point's firing sequence, no per-laser offset, [0, 360)
  uint8_t laser = 0;                 // index in the packet's firing order
  uint8_t firing = 0;                // firing sequence within the packet (0..23 or 0..11; dual 0..11 or 0..5)
  ReturnTag ret = ReturnTag::Single;
};

struct DecoderConfig {
  Model model = Model::VLP16;
  ReturnSelect returns = ReturnSelect::All;
  TimeSource time_source = TimeSource::SensorTopOfHour;
  float min_range_m = 0.f;  // returns closer than this are dropped (0: keep all non-zero)
  float max_range_m = 0.f;  // returns farther than this are dropped (0: no limit)
};

struct DecoderStats {
  uint64_t packets = 0;  // accepted
  uint64_t bad_size = 0;
  uint64_t bad_block = 0;        // missing 0xFFEE flag or azimuth >= 360 deg
  uint64_t wrong_model = 0;      // product id differs from the configured model
  uint64_t bad_return_mode = 0;  // unknown return-mode byte
  uint64_t points = 0;
  uint64_t no_return = 0;      // zero-range channels
  uint64_t out_of_range = 0;   // dropped by min/max range
  uint64_t azimuth_jumps = 0;  // blocks after a jump inside a packet (FOV limit); timed by the rotation rate
  uint64_t azimuth_steps_back = 0;  // blocks up to 5 deg behind the previous one: timed as if no step
};

// What one accepted packet covered.
struct PacketSummary {
  int64_t t_first_ns = 0;  // first firing of the packet
  int64_t t_last_ns = 0;   // start of its last firing sequence (later than nominal after an azimuth jump)
  float azimuth_first_deg = 0.f;
  float azimuth_last_deg = 0.f;
  uint32_t timestamp_us = 0;  // raw: microseconds past the hour
  ReturnMode mode = ReturnMode::Strongest;
  int firings = 0;  // distinct firing sequences
};

class PacketDecoder {
 public:
  explicit PacketDecoder(const DecoderConfig& config = {});

  // Appends the packet's points (and infos when given). host_t_ns: receive time (ns since the Unix epoch, or of
  // any clock with non-negative times; 0 if unknown; clamped to [0, 2^62]),
  // the time reference for SensorTopOfHour before the first packet, or the time itself for HostReceive.
  // Returns nullopt and counts the reason when the packet is rejected.
  std::optional<PacketSummary> decode(std::span<const uint8_t> packet, int64_t host_t_ns,
                                      std::vector<Point>& points, std::vector<PointInfo>* infos = nullptr);

  // Forget the previous packet's time (e.g. when switching input files).
  void resetTime() { have_prev_ = false; }
  const DecoderStats& stats() const { return stats_; }
  const DecoderConfig& config() const { return config_; }

 private:
  int64_t absoluteTimeNs(uint32_t timestamp_us, int64_t host_t_ns, int64_t duration_ns);

  DecoderConfig config_;
  DecoderStats stats_;
  float cos_elevation_[32] = {};
  float sin_elevation_[32] = {};
  float azimuth_offset_deg_[32] = {};
  int64_t firing_offset_ns_[32] = {};
  uint16_t ring_[32] = {};
  bool have_prev_ = false;
  int64_t prev_t_ns_ = 0;
};

// Microseconds past the hour -> absolute ns in the hour whose result lies nearest reference_ns.
int64_t resolveTopOfHour(uint32_t timestamp_us, int64_t reference_ns);

// Fast cos/sin of an angle in degrees (table with linear interpolation, error < 1e-7).
void sinCosDeg(float deg, float& s, float& c);

}  // namespace liwo::velodyne
