#pragma once
// The project's IMU datagram (one UDP datagram per IMU reading), wire format v1, defined in docs/protocols.md:
// little-endian, magic "LIWI", version, length, status flags, sequence number, sensor time, gyro, accelerometer,
// optional temperature, CRC-32C over everything before it. ImuStream turns a datagram stream into ImuSamples
// and counts what went wrong on the way (gaps, duplicates, reorders, time going backwards, malformed input).
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "liwo/core/types.hpp"

namespace liwo {

inline constexpr std::array<uint8_t, 4> kImuMagic = {'L', 'I', 'W', 'I'};
inline constexpr uint8_t kImuVersion = 1;
inline constexpr size_t kImuDatagramBytes = 52;          // without temperature
inline constexpr size_t kImuDatagramBytesWithTemp = 56;  // with the optional temperature field

// Bits of ImuDatagram::status (sensor health as the IMU reports it; the decoder passes them through).
namespace imu_status {
inline constexpr uint16_t kGyroSaturated = 1u << 0;
inline constexpr uint16_t kAccSaturated = 1u << 1;
inline constexpr uint16_t kNotCalibrated = 1u << 2;
inline constexpr uint16_t kOverTemperature = 1u << 3;
inline constexpr uint16_t kSelfTestFailed = 1u << 4;
inline constexpr uint16_t kClockNotSynced = 1u << 5;
}  // namespace imu_status

struct ImuDatagram {
  uint32_t seq = 0;
  int64_t t_ns = 0;  // sensor clock
  std::array<float, 3> gyro_radps{};
  std::array<float, 3> acc_mps2{};
  uint16_t status = 0;
  std::optional<float> temp_degc;  // sent only when present (56-byte form)
};

// Encodes v1: 52 bytes, or 56 with temperature.
std::vector<uint8_t> encodeImuDatagram(const ImuDatagram& d);

enum class ImuDecodeError { None, TooShort, BadMagic, BadVersion, BadLength, BadCrc, NonFinite };
inline constexpr size_t kImuDecodeErrorCount = 7;
const char* toString(ImuDecodeError e);

// Decodes one datagram; the whole span must be exactly one datagram. On failure returns nullopt and, if err is
// given, why. Checks in order: size >= 8, magic, version, length field, size == length, CRC, all values finite.
std::optional<ImuDatagram> decodeImuDatagram(std::span<const uint8_t> bytes, ImuDecodeError* err = nullptr);

struct ImuStreamStats {
  uint64_t received = 0;                                       // datagrams pushed (valid or not)
  uint64_t accepted = 0;                                       // samples handed out
  uint64_t malformed = 0;                                      // sum of decode_errors
  std::array<uint64_t, kImuDecodeErrorCount> decode_errors{};  // indexed by ImuDecodeError
  uint64_t gaps = 0;            // times the sequence jumped forward by more than one
  uint64_t lost = 0;            // sequence numbers skipped and not (yet) seen late
  uint64_t duplicates = 0;      // a sequence number seen again (dropped)
  uint64_t reordered = 0;       // a skipped sequence number arriving late (dropped: time must increase)
  uint64_t too_old = 0;         // older than the reorder window, cannot tell late from duplicate (dropped)
  uint64_t time_backwards = 0;  // newer sequence number but sensor time not after the last sample (dropped)
  uint64_t restarts = 0;        // sender restarted (sequence went back, time did not) or stream resynchronised
  uint64_t decodeErrors(ImuDecodeError e) const { return decode_errors[static_cast<size_t>(e)]; }
};

// Stateful receiver side of one IMU: validates, orders and converts. Only samples with strictly increasing
// sequence number and sensor time come out, so the estimator never sees time run backwards -- except right after
// a resynchronisation (sender restart, sensor clock reset), which stats().restarts counts; watch it.
class ImuStream {
 public:
  // A backwards sequence jump larger than this is a sender restart, not a reorder.
  static constexpr uint32_t kRestartJump = 1024;
  static constexpr uint32_t kReorderWindow = 64;  // late datagrams within this many seqs are recognised
  // After this many consecutive too-old / time-backwards drops the stream resynchronises on the next datagram
  // (a sensor clock that jumped back must not silence the IMU forever).
  static constexpr uint32_t kResyncAfter = 16;

  std::optional<ImuSample> push(std::span<const uint8_t> bytes);
  std::optional<ImuSample> push(const ImuDatagram& d);

  const ImuStreamStats& stats() const { return stats_; }
  // The last accepted datagram (with status and temperature), if any.
  const std::optional<ImuDatagram>& last() const { return last_; }
  void reset() { *this = ImuStream{}; }

 private:
  void startAt(const ImuDatagram& d);
  std::optional<ImuSample> accept(const ImuDatagram& d);

  ImuStreamStats stats_;
  std::optional<ImuDatagram> last_;
  uint32_t newest_seq_ = 0;
  uint64_t seen_ = 0;  // bit k set: newest_seq_ - k was received (bit 0 is newest_seq_ itself)
  uint32_t consecutive_drops_ = 0;
};

ImuSample toImuSample(const ImuDatagram& d);
// The sender's side (simulator, replay): a sample as a datagram; values are rounded to float.
ImuDatagram toImuDatagram(const ImuSample& s, uint32_t seq, uint16_t status = 0);

}  // namespace liwo
