// Wheel frames -> WheelSample. Pulse counters: speed = (pulses / ticks_per_rev) * pi * diameter / dt, with the
// counter difference taken modulo 2^bits so any rollover width works.
#include "liwo/drivers/wheel_decoder.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace liwo {
namespace {

// A receive-time outlier at the anchor moves the long-baseline period by its delay over this many frames.
constexpr int64_t kNominalMinSteps = 256;
constexpr int64_t kNominalReanchorSteps = 4096;  // follows a slowly changing sender period

uint64_t lowMask(uint32_t n) {
  return n >= 64 ? ~uint64_t{0} : (uint64_t{1} << n) - 1;
}

const DbcSignal& requireSignal(const DbcMessage& m, const std::string& name, const char* role) {
  const DbcSignal* s = m.signal(name);
  if (s == nullptr)
    throw std::invalid_argument(std::string("wheel ") + role + " signal '" + name + "' not in " + m.name);
  return *s;
}

// Byte index of an 8-bit byte-aligned signal, or -1.
int alignedByte(const DbcSignal& s) {
  if (s.bit_length != 8) return -1;
  if (s.order == DbcByteOrder::Intel && s.start_bit % 8 == 0) return static_cast<int>(s.start_bit / 8);
  if (s.order == DbcByteOrder::Motorola && s.start_bit % 8 == 7) return static_cast<int>(s.start_bit / 8);
  return -1;
}

constexpr int kBackwardsBeforeRestart = 3;  // a clock that really jumped back: follow it after a few frames

}  // namespace

uint8_t liwoSum8(const CanFrame& f, uint32_t checksum_byte) {
  uint32_t sum = (f.id & 0xFF) + ((f.id >> 8) & 0xFF) + ((f.id >> 16) & 0xFF) + ((f.id >> 24) & 0xFF) + f.len;
  for (uint32_t k = 0; k < f.len && k < f.data.size(); ++k)
    if (k != checksum_byte) sum += f.data[k];
  return static_cast<uint8_t>(sum & 0xFF);
}

bool fillLiwoSum8(const DbcSignal& checksum, CanFrame& f) {
  const int b = alignedByte(checksum);
  if (b < 0 || b >= f.len) return false;
  f.data[static_cast<size_t>(b)] = liwoSum8(f, static_cast<uint32_t>(b));
  return true;
}

WheelDecoder::WheelDecoder(const DbcDatabase& db, WheelDecoderConfig config) : config_(std::move(config)) {
  const DbcMessage* m = config_.message_name.empty() ? db.message(config_.message_id, config_.extended)
                                                     : db.message(config_.message_name);
  if (m == nullptr)
    throw std::invalid_argument("wheel message " +
                                (config_.message_name.empty() ? "id " + std::to_string(config_.message_id)
                                                              : "'" + config_.message_name + "'") +
                                " not in the DBC");
  message_ = *m;
  id_ = m->id;
  extended_ = m->extended;
  left_ = requireSignal(message_, config_.left_signal, "left");
  right_ = requireSignal(message_, config_.right_signal, "right");
  if (!config_.counter_signal.empty())
    counter_ = requireSignal(message_, config_.counter_signal, "message counter");
  if (!config_.checksum_signal.empty()) checksum_ = requireSignal(message_, config_.checksum_signal, "checksum");
  if (!config_.left_direction_signal.empty())
    left_dir_ = requireSignal(message_, config_.left_direction_signal, "left direction");
  if (!config_.right_direction_signal.empty())
    right_dir_ = requireSignal(message_, config_.right_direction_signal, "right direction");
  if (config_.checksum == WheelChecksumKind::LiwoSum8 && (!checksum_ || alignedByte(*checksum_) < 0))
    throw std::invalid_argument("LiwoSum8 needs checksum_signal naming an 8-bit byte-aligned signal");
  if (!(config_.max_speed_mps > 0.0)) throw std::invalid_argument("wheel max_speed_mps must be > 0");
  if (config_.kind == WheelSignalKind::PulseCounter) {
    const uint32_t bits = std::min(left_.bit_length, right_.bit_length);
    if (config_.counter_bits == 0) config_.counter_bits = bits;
    if (config_.counter_bits > bits)
      throw std::invalid_argument("wheel counter_bits exceeds the signal's bit length");
    if (!(config_.ticks_per_rev > 0.0)) throw std::invalid_argument("wheel ticks_per_rev must be > 0");
    if (!(config_.left_diameter_m > 0.0) || !(config_.right_diameter_m > 0.0))
      throw std::invalid_argument("wheel left/right diameter must be > 0");
    if (config_.max_gap_ns <= 0) throw std::invalid_argument("wheel max_gap_ns must be > 0");
    counter_mask_ = lowMask(config_.counter_bits);
  } else if (!std::isfinite(config_.scale) || config_.scale == 0.0) {
    throw std::invalid_argument("wheel speed scale must be finite and non-zero");
  }
}

void WheelDecoder::learnNominalPeriod(int64_t t_ns) {
  if (counter_steps_ <= 0 || anchor_steps_ < 0) {  // counter (re)started: anchor here
    anchor_t_ns_ = t_ns;
    anchor_steps_ = 0;
    return;
  }
  anchor_steps_ += counter_steps_;
  if (anchor_steps_ >= kNominalMinSteps)
    nominal_period_ns_ = static_cast<double>(t_ns - anchor_t_ns_) / static_cast<double>(anchor_steps_);
  // The sender changed its period (the short-run estimate is far off): start over rather than mistime pulses.
  if (nominal_period_ns_ > 0.0 && period_ns_ > 0.0 && std::abs(period_ns_ / nominal_period_ns_ - 1.0) > 0.5) {
    nominal_period_ns_ = 0.0;
    anchor_t_ns_ = t_ns;
    anchor_steps_ = 0;
  } else if (anchor_steps_ >= kNominalReanchorSteps) {
    anchor_t_ns_ = t_ns;  // the estimate stays until kNominalMinSteps more
    anchor_steps_ = 0;
  }
}

void WheelDecoder::restart(const CanFrame& f, uint64_t left, uint64_t right) {
  have_prev_ = true;
  prev_t_ns_ = f.t_ns;
  prev_left_ = left;
  prev_right_ = right;
}

std::optional<WheelSample> WheelDecoder::push(const CanFrame& f) {
  if (!matches(f)) return std::nullopt;
  ++stats_.frames;
  const bool pulses = config_.kind == WheelSignalKind::PulseCounter;
  std::optional<int64_t> raw_l, raw_r;
  std::optional<double> phys_l, phys_r;
  if (pulses) {
    // Multiplexed counters: check the page through dbcDecode, then take the raw bits.
    if (dbcDecode(message_, left_, f) && dbcDecode(message_, right_, f)) {
      raw_l = dbcExtractRaw(left_, f);
      raw_r = dbcExtractRaw(right_, f);
    }
  } else {
    phys_l = dbcDecode(message_, left_, f);
    phys_r = dbcDecode(message_, right_, f);
  }
  std::optional<int64_t> msg_counter = counter_ ? dbcExtractRaw(*counter_, f) : std::nullopt;
  std::optional<int64_t> chk = checksum_ ? dbcExtractRaw(*checksum_, f) : std::nullopt;
  const std::optional<int64_t> dir_l = left_dir_ ? dbcExtractRaw(*left_dir_, f) : std::nullopt;
  const std::optional<int64_t> dir_r = right_dir_ ? dbcExtractRaw(*right_dir_, f) : std::nullopt;
  if ((pulses ? !(raw_l && raw_r) : !(phys_l && phys_r)) || (counter_ && !msg_counter) || (checksum_ && !chk) ||
      (left_dir_ && !dir_l) || (right_dir_ && !dir_r)) {
    ++stats_.short_frames;
    return std::nullopt;
  }
  if (checksum_) {
    ++stats_.checksums_seen;
    if (config_.checksum == WheelChecksumKind::LiwoSum8 &&
        static_cast<uint8_t>(*chk) != liwoSum8(f, static_cast<uint32_t>(alignedByte(*checksum_)))) {
      ++stats_.checksum_errors;
      return std::nullopt;
    }
  }
  if (have_prev_ && f.t_ns <= prev_t_ns_) {
    ++stats_.time_backwards;
    if (++backwards_in_row_ >= kBackwardsBeforeRestart) {
      have_prev_ = false;
      have_msg_counter_ = false;
      backwards_in_row_ = 0;
    }
    return std::nullopt;
  }
  backwards_in_row_ = 0;
  if (counter_) {
    const uint64_t mask = lowMask(counter_->bit_length);
    const uint64_t c = static_cast<uint64_t>(*msg_counter) & mask;
    // Whole counter ranges that passed since the previous counter, by time at the learned frame period: a
    // silence (a bus-off, frames dropped in a burst) longer than one range is otherwise invisible, and the
    // counter back at its previous value is then lost frames, not a repeat.
    const double range = static_cast<double>(mask) + 1.0;
    const int64_t skipped = static_cast<int64_t>((c - prev_msg_counter_ - 1) & mask);  // range - 1 if c == prev
    const bool timed = have_msg_counter_ && period_ns_ > 0.0 && mask < (uint64_t{1} << 20);
    const double frames = timed ? static_cast<double>(f.t_ns - prev_msg_counter_t_ns_) / period_ns_ : 0.0;
    if (have_msg_counter_ && c == prev_msg_counter_ && (!timed || frames < range / 2)) {
      ++stats_.counter_repeats;  // a re-sent stale frame: for pulses it would read as standstill
      return std::nullopt;
    }
    const int64_t ranges =
        timed ? std::max<int64_t>(0, std::llround((frames - 1.0 - static_cast<double>(skipped)) / range)) : 0;
    counter_steps_ = have_msg_counter_ ? 1 + skipped + ranges * static_cast<int64_t>(mask + 1) : 0;
    if (have_msg_counter_ && (c != ((prev_msg_counter_ + 1) & mask) || ranges > 0)) {
      ++stats_.counter_gaps;
      stats_.lost_frames += skipped + ranges * static_cast<int64_t>(mask + 1);
    } else if (have_msg_counter_ && f.t_ns > prev_msg_counter_t_ns_) {
      const double dt = static_cast<double>(f.t_ns - prev_msg_counter_t_ns_);
      period_ns_ = period_ns_ == 0.0 ? dt : period_ns_ + (dt - period_ns_) / 16.0;
    }
    have_msg_counter_ = true;
    prev_msg_counter_ = c;
    prev_msg_counter_t_ns_ = f.t_ns;
    learnNominalPeriod(f.t_ns);
  }
  const double sign_l = dir_l && *dir_l == config_.reverse_value ? -1.0 : 1.0;
  const double sign_r = dir_r && *dir_r == config_.reverse_value ? -1.0 : 1.0;
  if (pulses) return pushPulses(f, static_cast<uint64_t>(*raw_l), static_cast<uint64_t>(*raw_r), sign_l, sign_r);

  const double to_mps = config_.scale * (config_.unit == WheelSpeedUnit::Kmh ? 1.0 / 3.6 : 1.0);
  WheelSample s;
  s.t_ns = f.t_ns;
  s.left_mps = sign_l * *phys_l * to_mps;
  s.right_mps = sign_r * *phys_r * to_mps;
  have_prev_ = true;
  prev_t_ns_ = f.t_ns;
  if (!(std::abs(s.left_mps) <= config_.max_speed_mps) || !(std::abs(s.right_mps) <= config_.max_speed_mps)) {
    ++stats_.absurd_jumps;
    return std::nullopt;
  }
  ++stats_.samples;
  return s;
}

std::optional<WheelSample> WheelDecoder::pushPulses(const CanFrame& f, uint64_t left, uint64_t right,
                                                    double sign_l, double sign_r) {
  if (!have_prev_) {
    restart(f, left, right);
    return std::nullopt;
  }
  const int64_t dt_ns = f.t_ns - prev_t_ns_;
  if (dt_ns > config_.max_gap_ns) {
    ++stats_.gaps_restarted;
    restart(f, left, right);
    return std::nullopt;
  }
  const bool nominal = nominal_period_ns_ > 0.0 && counter_steps_ > 0;
  const int64_t interval_ns =
      nominal ? std::llround(static_cast<double>(counter_steps_) * nominal_period_ns_) : dt_ns;
  const double dt_s = static_cast<double>(interval_ns) * 1e-9;
  const double dl = static_cast<double>((left - prev_left_) & counter_mask_);
  const double dr = static_cast<double>((right - prev_right_) & counter_mask_);
  WheelSample s;
  // A mean speed over the interval belongs to its middle; sample times still increase through a burst.
  s.t_ns = std::max(f.t_ns - interval_ns / 2, last_sample_t_ns_ + 1);
  if (!(dt_s > 0.0)) {
    restart(f, left, right);
    return std::nullopt;
  }
  s.left_mps = dl / config_.ticks_per_rev * std::numbers::pi * config_.left_diameter_m / dt_s;
  s.right_mps = dr / config_.ticks_per_rev * std::numbers::pi * config_.right_diameter_m / dt_s;
  s.resolution_mps = std::numbers::pi * std::max(config_.left_diameter_m, config_.right_diameter_m) /
                     config_.ticks_per_rev / dt_s;
  restart(f, left, right);
  if (!(s.left_mps <= config_.max_speed_mps) || !(s.right_mps <= config_.max_speed_mps)) {
    ++stats_.absurd_jumps;  // e.g. an ECU reset of the counter; the next frame continues from this one
    return std::nullopt;
  }
  s.left_mps *= sign_l;  // the direction of the frame that closes the interval
  s.right_mps *= sign_r;
  last_sample_t_ns_ = s.t_ns;
  if (nominal) ++stats_.nominal_intervals;
  ++stats_.samples;
  return s;
}

double WheelDecoder::yawRateRadps(const WheelSample& s) const {
  return config_.track_width_m > 0.0 ? (s.right_mps - s.left_mps) / config_.track_width_m : 0.0;
}

}  // namespace liwo
