#include "liwo/drivers/sweep_assembler.hpp"

#include <algorithm>
#include <cmath>

namespace liwo::velodyne {
namespace {

double wrap360(double deg) {
  deg = std::fmod(deg, 360.0);
  return deg < 0.0 ? deg + 360.0 : deg;
}

}  // namespace

SweepAssembler::SweepAssembler(Model model, const SweepAssemblerConfig& config) : model_(model), config_(config) {
  config_.slices_per_rotation = std::max(1, config_.slices_per_rotation);
  config_.pool_size = std::max(2, config_.pool_size);
  config_.cut_azimuth_deg = wrap360(config_.cut_azimuth_deg);
  slice_width_deg_ = 360.0 / config_.slices_per_rotation;
  size_t reserve = config_.reserve_points;
  if (reserve == 0) {
    const double firings_per_s = 1e9 / static_cast<double>(sequencePeriodNs(model));
    reserve =
        static_cast<size_t>(lasersPerSequence(model) * firings_per_s / 5.0 * 1.25 / config_.slices_per_rotation);
  }
  pool_.resize(static_cast<size_t>(config_.pool_size));
  for (Sweep& s : pool_) s.points.reserve(reserve);
  state_.assign(pool_.size(), Slot::Free);
  partial_.assign(pool_.size(), false);
  ready_.reserve(pool_.size());
  scratch_points_.reserve(kBlocksPerPacket * kChannelsPerBlock);
  scratch_infos_.reserve(kBlocksPerPacket * kChannelsPerBlock);
}

bool SweepAssembler::startSweep(bool at_boundary) {
  int slot = -1;
  for (size_t i = 0; i < state_.size(); ++i)
    if (state_[i] == Slot::Free) {
      slot = static_cast<int>(i);
      break;
    }
  if (slot < 0 && !ready_.empty()) {  // consumer is behind: recycle the oldest ready sweep
    slot = ready_.front();
    ready_.erase(ready_.begin());
    ++stats_.dropped_sweeps;
  }
  current_ = slot;
  current_at_boundary_ = at_boundary;
  if (slot < 0) return false;
  state_[slot] = Slot::Filling;
  Sweep& s = pool_[slot];
  s.points.clear();
  s.t_begin_ns = 0;
  s.t_end_ns = 0;
  return true;
}

void SweepAssembler::endSweep(bool reached_boundary) {
  if (current_ < 0) return;
  const int slot = current_;
  current_ = -1;
  Sweep& s = pool_[slot];
  const bool partial = !(current_at_boundary_ && reached_boundary);
  if (s.points.empty() || (partial && !config_.emit_partial)) {
    if (!s.points.empty()) ++stats_.partial;
    state_[slot] = Slot::Free;
    return;
  }
  ++(partial ? stats_.partial : stats_.complete);
  s.seq = next_seq_++;
  partial_[slot] = partial;
  state_[slot] = Slot::Ready;
  ready_.push_back(slot);
}

bool SweepAssembler::discontinuity(const PacketSummary& packet) {
  const int64_t seq_ns = sequencePeriodNs(model_);
  const int64_t missing_ns = packet.t_first_ns - prev_packet_.t_last_ns - seq_ns;  // 0 when back to back
  const double prev_span = wrap360(prev_packet_.azimuth_last_deg - prev_packet_.azimuth_first_deg);
  const double deg_per_ns = prev_packet_.t_last_ns > prev_packet_.t_first_ns
                                ? prev_span / static_cast<double>(prev_packet_.t_last_ns - prev_packet_.t_first_ns)
                                : 0.0;
  const double step_deg = wrap360(packet.azimuth_first_deg - prev_packet_.azimuth_last_deg);
  const int64_t packet_ns = packet.firings * seq_ns;
  // Backwards by more than a packet: sensor or clock restart (less is the error of timing blocks after a FOV
  // jump).
  if (missing_ns < -packet_ns) {
    ++stats_.time_gaps;
    return true;
  }
  const int64_t loss_ns = packet_ns / 2;
  if (missing_ns > loss_ns) {  // lost packets, or a field-of-view limit
    ++stats_.time_gaps;
    const int64_t max_gap = config_.max_gap_ns > 0 ? config_.max_gap_ns : loss_ns;
    if (missing_ns > max_gap) return true;
    // A tolerated gap must still agree with a steady rotation, else it is a jump.
    const double expected = wrap360(deg_per_ns * static_cast<double>(missing_ns + seq_ns));
    double err = std::fabs(step_deg - expected);
    err = std::min(err, 360.0 - err);
    if (err > 5.0 + 0.05 * expected) return ++stats_.azimuth_jumps, true;
    return false;
  }
  const double max_jump = config_.max_azimuth_jump_deg > 0 ? config_.max_azimuth_jump_deg : 0.5 * prev_span + 0.5;
  if (step_deg > max_jump && step_deg < 359.5) return ++stats_.azimuth_jumps, true;  // tiny backward steps: noise
  return false;
}

void SweepAssembler::add(const PacketSummary& packet, std::span<const Point> points,
                         std::span<const PointInfo> infos) {
  if (have_prev_packet_ && discontinuity(packet)) {
    endSweep(false);
    current_slice_ = -1;
  }
  have_prev_packet_ = true;
  prev_packet_ = packet;

  const size_t n = std::min(points.size(), infos.size());
  for (size_t i = 0; i < n; ++i) {
    const float az = infos[i].sequence_azimuth_deg;
    if (az != prev_az_deg_ || current_slice_ < 0) {  // points of one firing sequence share its azimuth
      prev_az_deg_ = az;
      double rel = az - config_.cut_azimuth_deg;  // both in [0, 360)
      if (rel < 0.0) rel += 360.0;
      const int slice = std::min(static_cast<int>(rel / slice_width_deg_), config_.slices_per_rotation - 1);
      const bool wrapped = rel < prev_rel_deg_ - 180.0;  // crossed the cut (needed when there is one slice)
      prev_rel_deg_ = rel;
      if (slice != current_slice_ || wrapped) {
        const bool boundary = current_slice_ >= 0;  // a crossing seen inside continuous data
        endSweep(boundary);
        current_slice_ = slice;
        startSweep(boundary);
      }
    }
    if (current_ < 0) continue;  // defensive: the sweep just ended is always there to recycle
    Sweep& s = pool_[current_];
    if (s.points.size() == s.points.capacity()) ++stats_.capacity_growths;
    if (s.points.empty()) s.t_begin_ns = points[i].t_ns;
    s.points.push_back(points[i]);
    s.t_begin_ns = std::min(s.t_begin_ns, points[i].t_ns);
    s.t_end_ns = std::max(s.t_end_ns, points[i].t_ns);
  }
}

bool SweepAssembler::addPacket(PacketDecoder& decoder, std::span<const uint8_t> payload, int64_t host_t_ns) {
  scratch_points_.clear();
  scratch_infos_.clear();
  const auto summary = decoder.decode(payload, host_t_ns, scratch_points_, &scratch_infos_);
  if (!summary) return false;
  add(*summary, scratch_points_, scratch_infos_);
  return true;
}

void SweepAssembler::flush() {
  endSweep(false);
  current_slice_ = -1;
  have_prev_packet_ = false;
}

SweepHandle SweepAssembler::pop() {
  if (ready_.empty()) return {};
  const int slot = ready_.front();
  ready_.erase(ready_.begin());
  state_[slot] = Slot::Out;
  return {&pool_[slot], partial_[slot], slot};
}

void SweepAssembler::release(const SweepHandle& handle) {
  if (handle.slot < 0 || handle.slot >= static_cast<int>(pool_.size())) return;
  if (state_[handle.slot] == Slot::Out) state_[handle.slot] = Slot::Free;
}

}  // namespace liwo::velodyne
