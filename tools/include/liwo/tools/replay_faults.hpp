#pragma once
// Fault injection for liwo-replay (issue #8): random IMU datagram loss, duplication, reordering, bad CRCs and
// NaNs; LiDAR and wheel silences; a sensor clock jump; bad wheel checksums, repeated wheel message counters, a
// wheel counter jump and a wheel counter wrap. Every
// random choice comes from --seed, so the same plan on the same recording injects exactly the same faults.
#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include "liwo/drivers/can_frame.hpp"
#include "liwo/drivers/dbc.hpp"

namespace liwo::replay {

struct TimeWindow {  // seconds from the replay's start (wall time)
  double start_s = 0.0, duration_s = 0.0;
  bool contains(double t_s) const { return duration_s > 0.0 && t_s >= start_s && t_s < start_s + duration_s; }
};

enum class ClockSensor { None, Lidar, Imu };

struct FaultPlan {
  uint64_t seed = 1;
  // IMU, per datagram; the kinds are exclusive (one uniform draw per datagram), so their sum must be <= 1.
  double drop_imu = 0.0, dup_imu = 0.0, reorder_imu = 0.0, corrupt_imu = 0.0, nan_imu = 0.0;
  TimeWindow lidar_gap, wheel_gap;
  ClockSensor clock_sensor = ClockSensor::None;
  double clock_at_s = 0.0, clock_delta_s = 0.0;
  double bad_wheel_checksum = 0.0;             // per wheel frame
  double bad_wheel_counter = 0.0;              // per wheel frame: the message counter repeats the last one sent
  std::optional<double> wheel_counter_jump_s;  // from then on: pulse and message counters jump
  std::optional<double> wheel_counter_wrap_s;  // counters shifted from the start so they wrap at this time
  bool any() const;
};

// "START:DURATION" (seconds, both >= 0, duration > 0); throws std::invalid_argument naming the option.
TimeWindow parseTimeWindow(const std::string& text, const std::string& option);
// "SENSOR:AT:DELTA_S" with SENSOR lidar|imu (CAN frames carry no time); throws std::invalid_argument.
void parseClockJump(const std::string& text, FaultPlan& plan);
// Throws std::invalid_argument when a probability is outside [0, 1] or the IMU ones sum above 1.
void validate(const FaultPlan& plan);

struct FaultCounts {
  uint64_t imu_dropped = 0, imu_duplicated = 0, imu_reordered = 0, imu_corrupted = 0, imu_nan = 0;
  uint64_t lidar_gap_dropped = 0, wheel_gap_dropped = 0;  // packets/frames not sent inside the gaps
  uint64_t clock_jumped = 0;                              // packets sent with the shifted clock
  uint64_t wheel_bad_checksum = 0, wheel_counter_jumped = 0;
  uint64_t wheel_bad_counter = 0;  // frames sent with the previous frame's message counter
  uint64_t wheel_counter_wrapped =
      0;  // frames on which a shifted pulse counter rolled over (--wheel-counter-wrap)
};

enum class ImuFault { None, Drop, Duplicate, Reorder, Corrupt, Nan };

// The deterministic random source of the plan (splitmix64: the same numbers on every platform).
class FaultRandom {
 public:
  explicit FaultRandom(uint64_t seed) : state_(seed) {}
  uint64_t next();
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)

 private:
  uint64_t state_;
};

// Which IMU fault the draw u in [0, 1) selects under the plan.
ImuFault imuFaultFor(const FaultPlan& plan, double u);
// Byte damage on a valid IMU datagram: a wrong CRC, or a NaN in gyro/acc component `field` (0..5) with a
// correct CRC.
void corruptImuCrc(std::span<uint8_t> datagram);
void putImuNan(std::span<uint8_t> datagram, int field);

// Wheel-frame faults through the recording's DBC message.
class WheelFaults {
 public:
  WheelFaults() = default;  // no wheel faults
  // Throws std::invalid_argument when the plan needs a signal the message lacks (checksum, counters).
  WheelFaults(const FaultPlan& plan, const DbcMessage& message, const std::string& left, const std::string& right,
              const std::string& counter, const std::string& checksum, bool liwo_sum8, bool pulse);
  // --wheel-counter-wrap: `at` is the frame sent first at or after the wrap time, as recorded. From then on
  // every frame's pulse counters and message counter are shifted so that this frame carries their maximum
  // (the next frames roll over to 0). Throws std::invalid_argument without pulse counters.
  void setWrapAt(const CanFrame& at);
  // Applies the counter wrap and jump, then the checksum and counter faults, to a frame sent at t_s; counts
  // them. Call it for every frame that is sent, in order (a repeated counter copies the last frame sent). A
  // repeated counter is only put on a frame whose checksum is left intact and whose predecessor was sent
  // undamaged, so the wheel decoder sees each one as exactly one counter repeat.
  void apply(CanFrame& f, double t_s, FaultRandom& rng, FaultCounts& counts);

 private:
  void refreshChecksum(CanFrame& f) const;
  int64_t wrap_left_ = 0, wrap_right_ = 0, wrap_counter_ = 0;  // added to the raw counters (modulo their range)
  bool wrap_on_ = false;
  bool have_last_ = false, last_damaged_ = false;
  int64_t last_counter_ = 0, last_left_ = 0, last_right_ = 0;  // of the last frame sent
  FaultPlan plan_;
  uint32_t id_ = 0;
  bool extended_ = false;
  std::optional<DbcSignal> left_, right_, counter_, checksum_;
  bool liwo_sum8_ = false, pulse_ = false;
};

}  // namespace liwo::replay
