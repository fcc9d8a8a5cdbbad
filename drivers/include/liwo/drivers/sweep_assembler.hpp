#pragma once
// Decoded Velodyne packets -> sweeps (whole rotations, or N slices of one). A rotation is cut where the firing
// sequence azimuth crosses cut_azimuth_deg (Velodyne's clockwise azimuth; with the default 0 a sweep starts
// straight ahead, +x, and turns clockwise seen from above). Whole firing sequences stay together, so a
// VLP-32C point may lie up to 4.2 deg across the cut (its per-laser offset). A time gap or azimuth jump between
// packets (packet loss, sensor restart) ends the current sweep as partial. Sweeps come from a fixed pool and are
// refilled in place: no allocation per packet once every pool sweep has grown to a rotation's size.
// Not thread-safe: call everything from one thread (hand the Sweep's contents to other threads yourself).
#include <cstdint>
#include <span>
#include <vector>

#include "liwo/core/types.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"

namespace liwo::velodyne {

struct SweepAssemblerConfig {
  double cut_azimuth_deg = 0.0;
  int slices_per_rotation = 1;  // > 1: emit each rotation as this many equal azimuth slices
  int pool_size = 4;            // sweeps being filled + ready + handed out
  size_t reserve_points = 0;    // capacity of every pool sweep; 0: a rotation at 5 Hz single return (+25 %)
  // Missing time between packets (beyond half a packet it is counted as a gap) up to which the sweep goes on,
  // provided the azimuth advanced as a steady rotation would; 0: any gap ends the sweep. Sensors with a limited
  // field of view need at least their blind time here.
  int64_t max_gap_ns = 0;
  double max_azimuth_jump_deg = 0.0;  // jump between back-to-back packets that ends a sweep; 0: half a packet
  bool emit_partial = true;           // hand out sweeps cut short by a gap / the start of the stream
};

struct SweepStats {
  uint64_t complete = 0;          // sweeps that spanned a whole rotation (or slice)
  uint64_t partial = 0;           // sweeps cut short (start of stream, gap, flush)
  uint64_t time_gaps = 0;         // missing data between packets (lost packets, FOV limit, clock jumps)
  uint64_t azimuth_jumps = 0;     // azimuth inconsistent with a steady rotation
  uint64_t dropped_sweeps = 0;    // ready sweeps recycled because the consumer did not take them in time
                                  // (with every other pool sweep held, the one just finished is recycled)
  uint64_t capacity_growths = 0;  // pool sweeps that had to grow (allocations)
};

struct SweepHandle {
  Sweep* sweep = nullptr;
  bool partial = false;
  int slot = -1;
  explicit operator bool() const { return sweep != nullptr; }
};

class SweepAssembler {
 public:
  explicit SweepAssembler(Model model, const SweepAssemblerConfig& config = {});

  // One decoded packet: its summary and the points/infos decode() appended for it (same length).
  void add(const PacketSummary& packet, std::span<const Point> points, std::span<const PointInfo> infos);
  // Decodes with `decoder` into internal scratch buffers and adds the packet; false when it was rejected.
  bool addPacket(PacketDecoder& decoder, std::span<const uint8_t> payload, int64_t host_t_ns);
  // End of input: the sweep being filled is ended as partial.
  void flush();

  // Oldest ready sweep (empty handle if none). The sweep stays valid until release().
  SweepHandle pop();
  void release(const SweepHandle& handle);
  size_t readyCount() const { return ready_.size(); }
  const SweepStats& stats() const { return stats_; }

 private:
  enum class Slot : uint8_t { Free, Filling, Ready, Out };
  bool discontinuity(const PacketSummary& packet);
  bool startSweep(bool at_boundary);
  void endSweep(bool reached_boundary);

  Model model_;
  SweepAssemblerConfig config_;
  double slice_width_deg_;
  std::vector<Sweep> pool_;
  std::vector<Slot> state_;
  std::vector<bool> partial_;
  std::vector<int> ready_;  // FIFO of slots, capacity pool_size
  int current_ = -1;
  bool current_at_boundary_ = false;
  int current_slice_ = -1;
  double prev_rel_deg_ = 0.0;
  float prev_az_deg_ = -1.f;
  bool have_prev_packet_ = false;
  PacketSummary prev_packet_;
  uint64_t next_seq_ = 0;
  SweepStats stats_;
  std::vector<Point> scratch_points_;
  std::vector<PointInfo> scratch_infos_;
};

}  // namespace liwo::velodyne
