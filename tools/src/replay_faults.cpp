// Fault injection of liwo-replay: plan parsing, the deterministic random source, IMU and wheel frame damage.
#include "liwo/tools/replay_faults.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

#include "liwo/drivers/wheel_decoder.hpp"
#include "liwo/tools/replay_time.hpp"

namespace liwo::replay {
namespace {

double parseNumber(const std::string& text, const std::string& option) {
  size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v))
    throw std::invalid_argument(option + ": '" + text + "' is not a number");
  return v;
}

std::vector<std::string> splitColons(const std::string& text) {
  std::vector<std::string> parts(1);
  for (const char c : text) {
    if (c == ':')
      parts.emplace_back();
    else
      parts.back() += c;
  }
  return parts;
}

void checkProbability(double p, const char* option) {
  if (!(p >= 0.0 && p <= 1.0))
    throw std::invalid_argument(std::string(option) + ": probability must be in [0, 1], got " + std::to_string(p));
}

int64_t wrapRaw(int64_t raw, uint32_t bits) {
  if (bits >= 63) return raw;
  const int64_t mod = int64_t{1} << bits;
  return ((raw % mod) + mod) % mod;
}

}  // namespace

bool FaultPlan::any() const {
  return drop_imu > 0 || dup_imu > 0 || reorder_imu > 0 || corrupt_imu > 0 || nan_imu > 0 ||
         lidar_gap.duration_s > 0 || wheel_gap.duration_s > 0 || clock_sensor != ClockSensor::None ||
         bad_wheel_checksum > 0 || bad_wheel_counter > 0 || wheel_counter_jump_s.has_value() ||
         wheel_counter_wrap_s.has_value();
}

TimeWindow parseTimeWindow(const std::string& text, const std::string& option) {
  const auto parts = splitColons(text);
  if (parts.size() != 2) throw std::invalid_argument(option + ": expected START:DURATION, got '" + text + "'");
  TimeWindow w{parseNumber(parts[0], option), parseNumber(parts[1], option)};
  if (w.start_s < 0.0 || w.duration_s <= 0.0)
    throw std::invalid_argument(option + ": START must be >= 0 and DURATION > 0, got '" + text + "'");
  return w;
}

void parseClockJump(const std::string& text, FaultPlan& plan) {
  const auto parts = splitColons(text);
  if (parts.size() != 3)
    throw std::invalid_argument("--clock-jump: expected SENSOR:AT:DELTA_S, got '" + text + "'");
  if (parts[0] == "lidar")
    plan.clock_sensor = ClockSensor::Lidar;
  else if (parts[0] == "imu")
    plan.clock_sensor = ClockSensor::Imu;
  else
    throw std::invalid_argument("--clock-jump: SENSOR must be lidar or imu (CAN frames carry no time), got '" +
                                parts[0] + "'");
  plan.clock_at_s = parseNumber(parts[1], "--clock-jump");
  plan.clock_delta_s = parseNumber(parts[2], "--clock-jump");
  if (plan.clock_at_s < 0.0) throw std::invalid_argument("--clock-jump: AT must be >= 0");
  if (std::abs(plan.clock_delta_s) > 1e6) throw std::invalid_argument("--clock-jump: |DELTA_S| must be <= 1e6");
}

void validate(const FaultPlan& p) {
  checkProbability(p.drop_imu, "--drop-imu");
  checkProbability(p.dup_imu, "--dup-imu");
  checkProbability(p.reorder_imu, "--reorder-imu");
  checkProbability(p.corrupt_imu, "--corrupt-imu");
  checkProbability(p.nan_imu, "--nan-imu");
  checkProbability(p.bad_wheel_checksum, "--bad-wheel-checksum");
  checkProbability(p.bad_wheel_counter, "--bad-wheel-counter");
  if (p.drop_imu + p.dup_imu + p.reorder_imu + p.corrupt_imu + p.nan_imu > 1.0 + 1e-12)
    throw std::invalid_argument(
        "IMU fault probabilities (--drop/--dup/--reorder/--corrupt/--nan-imu) sum above 1");
  if (p.wheel_counter_jump_s && *p.wheel_counter_jump_s < 0.0)
    throw std::invalid_argument("--wheel-counter-jump: AT must be >= 0");
  if (p.wheel_counter_wrap_s && *p.wheel_counter_wrap_s < 0.0)
    throw std::invalid_argument("--wheel-counter-wrap: AT must be >= 0");
}

uint64_t FaultRandom::next() {
  uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

ImuFault imuFaultFor(const FaultPlan& p, double u) {
  double edge = p.drop_imu;
  if (u < edge) return ImuFault::Drop;
  if (u < (edge += p.dup_imu)) return ImuFault::Duplicate;
  if (u < (edge += p.reorder_imu)) return ImuFault::Reorder;
  if (u < (edge += p.corrupt_imu)) return ImuFault::Corrupt;
  if (u < (edge += p.nan_imu)) return ImuFault::Nan;
  return ImuFault::None;
}

void corruptImuCrc(std::span<uint8_t> datagram) {
  if (datagram.empty()) return;
  datagram[datagram.size() - 1] ^= 0xA5;  // any change of the stored CRC makes it wrong
}

void putImuNan(std::span<uint8_t> datagram, int field) {
  constexpr size_t kFirstFloat = 24;  // gyro x; acc follows at 36
  const size_t at = kFirstFloat + 4 * static_cast<size_t>(field % 6);
  if (datagram.size() < at + 4) return;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(datagram.data() + at, &nan, 4);  // little-endian host (x86-64, ARM64), like the encoder
  refreshImuCrc(datagram);
}

WheelFaults::WheelFaults(const FaultPlan& plan, const DbcMessage& message, const std::string& left,
                         const std::string& right, const std::string& counter, const std::string& checksum,
                         bool liwo_sum8, bool pulse)
    : plan_(plan), id_(message.id), extended_(message.extended), liwo_sum8_(liwo_sum8), pulse_(pulse) {
  const auto find = [&](const std::string& name) -> std::optional<DbcSignal> {
    if (name.empty()) return std::nullopt;
    const DbcSignal* s = message.signal(name);
    if (s == nullptr) return std::nullopt;
    return *s;
  };
  left_ = find(left);
  right_ = find(right);
  counter_ = find(counter);
  checksum_ = find(checksum);
  if (plan.bad_wheel_checksum > 0.0 && !checksum_)
    throw std::invalid_argument("--bad-wheel-checksum: the recording's wheel message " + message.name +
                                " has no checksum signal");
  if (plan.wheel_counter_jump_s && !counter_ && !(pulse && left_ && right_))
    throw std::invalid_argument("--wheel-counter-jump: the wheel message " + message.name +
                                " has neither a message counter nor pulse counters");
  if (plan.bad_wheel_counter > 0.0 && !counter_)
    throw std::invalid_argument("--bad-wheel-counter: the recording's wheel message " + message.name +
                                " has no message counter signal");
  if (plan.wheel_counter_wrap_s && !(pulse && left_ && right_))
    throw std::invalid_argument("--wheel-counter-wrap: the wheel message " + message.name +
                                " carries no pulse counters");
}

void WheelFaults::setWrapAt(const CanFrame& at) {
  if (!(pulse_ && left_ && right_)) throw std::invalid_argument("--wheel-counter-wrap: no pulse counters");
  // Offset = (max - raw at the wrap frame) modulo the range: that frame then carries the maximum.
  const auto offset = [&](const std::optional<DbcSignal>& s) -> int64_t {
    if (!s) return 0;
    const auto raw = dbcExtractRaw(*s, at);
    if (!raw) return 0;
    const int64_t max = s->bit_length >= 63 ? 0 : (int64_t{1} << s->bit_length) - 1;
    return wrapRaw(max - *raw, s->bit_length);
  };
  wrap_left_ = offset(left_);
  wrap_right_ = offset(right_);
  wrap_counter_ = offset(counter_);
  wrap_on_ = true;
}

void WheelFaults::refreshChecksum(CanFrame& f) const {
  if (liwo_sum8_ && checksum_) fillLiwoSum8(*checksum_, f);
}

void WheelFaults::apply(CanFrame& f, double t_s, FaultRandom& rng, FaultCounts& counts) {
  if (f.error || f.rtr || f.id != id_ || f.extended != extended_) return;
  const auto shift = [&](const std::optional<DbcSignal>& s, int64_t by) {
    if (!s || by == 0) return;
    if (const auto raw = dbcExtractRaw(*s, f)) dbcInsertRaw(*s, wrapRaw(*raw + by, s->bit_length), f);
  };
  bool changed = false;
  if (wrap_on_) {
    shift(left_, wrap_left_);
    shift(right_, wrap_right_);
    shift(counter_, wrap_counter_);
    changed = true;
  }
  if (plan_.wheel_counter_jump_s && t_s >= *plan_.wheel_counter_jump_s) {
    // Half the range: the decoder cannot take it for ordinary motion (an ECU reset / corrupted counter).
    bool jumped = false;
    const auto jump = [&](const std::optional<DbcSignal>& s) {
      if (s && dbcExtractRaw(*s, f)) {
        shift(s, int64_t{1} << (s->bit_length - 1));
        jumped = true;
      }
    };
    if (pulse_) {
      jump(left_);
      jump(right_);
    }
    jump(counter_);
    if (jumped) ++counts.wheel_counter_jumped;
    changed = changed || jumped;
  }
  if (changed) refreshChecksum(f);
  bool damaged = false;
  if (plan_.bad_wheel_checksum > 0.0 && checksum_) {
    const bool bad = rng.uniform() < plan_.bad_wheel_checksum;  // one draw per frame, hit or not
    if (bad) {
      if (const auto raw = dbcExtractRaw(*checksum_, f)) {
        dbcInsertRaw(*checksum_, wrapRaw(*raw + 1, checksum_->bit_length), f);
        ++counts.wheel_bad_checksum;
        damaged = true;
      }
    }
  }
  if (plan_.bad_wheel_counter > 0.0 && counter_) {
    const bool bad = rng.uniform() < plan_.bad_wheel_counter;  // one draw per frame, hit or not
    // The decoder's reference is the last frame it accepted: that must be the last frame sent.
    if (bad && !damaged && have_last_ && !last_damaged_) {
      dbcInsertRaw(*counter_, last_counter_, f);
      refreshChecksum(f);  // only the counter is wrong
      ++counts.wheel_bad_counter;
      damaged = true;
    }
  }
  if (wrap_on_ && pulse_) {  // a pulse counter that went down on the wire rolled over
    const int64_t l = dbcExtractRaw(*left_, f).value_or(0), r = dbcExtractRaw(*right_, f).value_or(0);
    if (have_last_ && (l < last_left_ || r < last_right_)) ++counts.wheel_counter_wrapped;
    last_left_ = l;
    last_right_ = r;
  }
  if (counter_) last_counter_ = dbcExtractRaw(*counter_, f).value_or(0);
  have_last_ = true;
  last_damaged_ = damaged;
}

}  // namespace liwo::replay
