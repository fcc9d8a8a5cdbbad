#pragma once
// Wheel speeds from CAN frames: one DBC message carrying the rear left/right wheels either as rolling pulse
// counters (speed = counted pulses over the time between frames) or as speeds. Implausible frames are
// rejected and counted, never passed on.
#include <cstdint>
#include <optional>
#include <string>

#include "liwo/core/types.hpp"
#include "liwo/drivers/can_frame.hpp"
#include "liwo/drivers/dbc.hpp"

namespace liwo {

enum class WheelSignalKind { PulseCounter, Speed };
enum class WheelSpeedUnit { Kmh, Mps };
// None: a checksum signal is only counted as present. LiwoSum8: the liwo DBC's checksum (docs/can.md).
enum class WheelChecksumKind { None, LiwoSum8 };

struct WheelDecoderConfig {
  std::string message_name;  // looked up in the DBC; when empty, message_id/extended are used
  uint32_t message_id = 0;
  bool extended = false;
  std::string left_signal, right_signal;
  WheelSignalKind kind = WheelSignalKind::PulseCounter;
  // PulseCounter: raw counter LSBs (the DBC factor is not applied), rolling over at 2^counter_bits.
  uint32_t counter_bits = 0;  // 0: the signal's bit length
  double ticks_per_rev = 0.0;
  double left_diameter_m = 0.0, right_diameter_m = 0.0;
  // Speed: physical DBC value times scale, in unit.
  WheelSpeedUnit unit = WheelSpeedUnit::Kmh;
  double scale = 1.0;
  // Optional integrity signals (empty = absent).
  std::string counter_signal;   // message counter: gaps and repeats counted, repeated frames dropped
  std::string checksum_signal;  // checked with `checksum`, bad frames dropped
  WheelChecksumKind checksum = WheelChecksumKind::None;
  // Optional direction signals (empty = always forward): raw value reverse_value means the wheel turns
  // backwards, and its speed is negated (pulse counters alone cannot tell).
  std::string left_direction_signal, right_direction_signal;
  int64_t reverse_value = 1;
  double track_width_m = 0.0;  // not used for speeds; kept for yaw rate = (right - left) / track width
  // Plausibility limits.
  double max_speed_mps = 100.0;    // |speed| above this is an absurd jump: rejected
  int64_t max_gap_ns = 500000000;  // pulse counters: a longer gap may hide a rollover, so restart there
};

struct WheelDecoderStats {
  int64_t frames = 0;             // frames of the configured message (others are ignored, not counted)
  int64_t samples = 0;            // WheelSamples produced
  int64_t short_frames = 0;       // frame too short for a signal, or multiplexor selects another page
  int64_t time_backwards = 0;     // time not increasing from the previous frame: rejected
  int64_t absurd_jumps = 0;       // speed above max_speed_mps: rejected (pulse counters restart)
  int64_t gaps_restarted = 0;     // pulse counters: time gap above max_gap_ns, restarted without a sample
  int64_t counter_gaps = 0;       // message counter skipped values (lost frames)
  int64_t lost_frames = 0;        // frames those gaps skipped: modulo the counter's range, plus whole ranges the
                                  // time since the previous counter says passed (at the learned frame period)
  int64_t counter_repeats = 0;    // message counter repeated (within half a counter range of time): frame dropped
  int64_t checksums_seen = 0;     // frames that carried the checksum signal
  int64_t checksum_errors = 0;    // frames whose checksum did not match: dropped
  int64_t nominal_intervals = 0;  // pulse samples timed by counter steps x the long-run frame period
};

class WheelDecoder {
 public:
  // Throws std::invalid_argument naming the missing message or signal or the bad parameter.
  WheelDecoder(const DbcDatabase& db, WheelDecoderConfig config);
  bool matches(const CanFrame& f) const { return !f.error && !f.rtr && f.id == id_ && f.extended == extended_; }
  // A sample for a matching, plausible frame. Pulse counters give none on the first frame (and after a
  // restart); their sample is the mean speed between two frames, stamped at the middle of that interval. With a
  // message counter, once the frame period is known over a long baseline, the interval is the counter steps times
  // that period rather than the difference of receive times (a burst of late frames would read as absurd speeds).
  std::optional<WheelSample> push(const CanFrame& f);
  const WheelDecoderStats& stats() const { return stats_; }
  uint32_t messageId() const { return id_; }
  bool extendedId() const { return extended_; }
  const WheelDecoderConfig& config() const { return config_; }
  // Yaw rate (rad/s, left turn positive) of a sample from the rear wheel speeds and track_width_m.
  double yawRateRadps(const WheelSample& s) const;

 private:
  std::optional<WheelSample> pushPulses(const CanFrame& f, uint64_t left, uint64_t right, double sign_l,
                                        double sign_r);
  void restart(const CanFrame& f, uint64_t left, uint64_t right);
  WheelDecoderConfig config_;
  DbcMessage message_;
  DbcSignal left_, right_;  // copies, so a decoder does not depend on the database's lifetime
  std::optional<DbcSignal> counter_, checksum_, left_dir_, right_dir_;
  uint32_t id_ = 0;
  bool extended_ = false;
  uint64_t counter_mask_ = 0;
  WheelDecoderStats stats_;
  // Previous accepted frame, for pulse deltas and the message counter.
  bool have_prev_ = false;
  int64_t prev_t_ns_ = 0;
  uint64_t prev_left_ = 0, prev_right_ = 0;
  int backwards_in_row_ = 0;
  bool have_msg_counter_ = false;
  uint64_t prev_msg_counter_ = 0;
  int64_t prev_msg_counter_t_ns_ = 0;  // receive time of the frame that carried prev_msg_counter_
  double period_ns_ = 0.0;             // frame period, learned from consecutive counters (0: not yet)
  // Pulse intervals in frame periods, from the message counter: receive times jitter (a starved receiver
  // gets frames in bursts), the sender's schedule does not. 0: unknown (no counter, or it restarted).
  int64_t counter_steps_ = 0;
  int64_t anchor_t_ns_ = 0, anchor_steps_ = -1;  // long-baseline period: receive time and steps since an anchor
  double nominal_period_ns_ = 0.0;               // (t - anchor_t) / steps over >= kNominalMinSteps; 0: not yet
  int64_t last_sample_t_ns_ = 0;
  void learnNominalPeriod(int64_t t_ns);
};

// liwo sum8 checksum of a frame whose checksum occupies byte `checksum_byte`: (id & 0xFF) + ((id >> 8) & 0xFF)
// + ((id >> 16) & 0xFF) + ((id >> 24) & 0xFF) + len + every other payload byte, modulo 256.
uint8_t liwoSum8(const CanFrame& f, uint32_t checksum_byte);
// Writes the liwo sum8 checksum into `checksum` (an 8-bit, byte-aligned signal); false if it is not one.
bool fillLiwoSum8(const DbcSignal& checksum, CanFrame& f);

}  // namespace liwo
