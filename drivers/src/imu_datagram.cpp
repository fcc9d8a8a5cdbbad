#include "liwo/drivers/imu_datagram.hpp"

#include <bit>
#include <cmath>
#include <cstring>

#include "liwo/drivers/crc.hpp"

namespace liwo {
namespace {

static_assert(std::endian::native == std::endian::little, "wire format is little-endian; add byte swaps");

// Field offsets of v1 (docs/protocols.md).
constexpr size_t kOffVersion = 4, kOffLength = 6, kOffStatus = 8, kOffSeq = 12, kOffTime = 16, kOffGyro = 24,
                 kOffAcc = 36, kOffTemp = 48;
constexpr size_t kMinHeader = 8;  // magic, version, reserved, length: enough to know what follows

template <typename T>
void put(std::vector<uint8_t>& out, size_t off, T v) {
  std::memcpy(out.data() + off, &v, sizeof(T));
}

template <typename T>
T get(std::span<const uint8_t> in, size_t off) {
  T v;
  std::memcpy(&v, in.data() + off, sizeof(T));
  return v;
}

bool allFinite(const ImuDatagram& d) {
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(d.gyro_radps[i]) || !std::isfinite(d.acc_mps2[i])) return false;
  return !d.temp_degc || std::isfinite(*d.temp_degc);
}

std::optional<ImuDatagram> fail(ImuDecodeError* err, ImuDecodeError e) {
  if (err) *err = e;
  return std::nullopt;
}

}  // namespace

std::vector<uint8_t> encodeImuDatagram(const ImuDatagram& d) {
  const size_t n = d.temp_degc ? kImuDatagramBytesWithTemp : kImuDatagramBytes;
  std::vector<uint8_t> out(n, 0);
  std::memcpy(out.data(), kImuMagic.data(), kImuMagic.size());
  out[kOffVersion] = kImuVersion;
  put<uint16_t>(out, kOffLength, static_cast<uint16_t>(n));
  put<uint16_t>(out, kOffStatus, d.status);
  put<uint32_t>(out, kOffSeq, d.seq);
  put<int64_t>(out, kOffTime, d.t_ns);
  for (size_t i = 0; i < 3; ++i) {
    put<float>(out, kOffGyro + 4 * i, d.gyro_radps[i]);
    put<float>(out, kOffAcc + 4 * i, d.acc_mps2[i]);
  }
  if (d.temp_degc) put<float>(out, kOffTemp, *d.temp_degc);
  put<uint32_t>(out, n - 4, crc32c(std::span<const uint8_t>(out.data(), n - 4)));
  return out;
}

const char* toString(ImuDecodeError e) {
  switch (e) {
    case ImuDecodeError::None:
      return "none";
    case ImuDecodeError::TooShort:
      return "too short";
    case ImuDecodeError::BadMagic:
      return "bad magic";
    case ImuDecodeError::BadVersion:
      return "bad version";
    case ImuDecodeError::BadLength:
      return "bad length";
    case ImuDecodeError::BadCrc:
      return "bad CRC";
    case ImuDecodeError::NonFinite:
      return "non-finite value";
  }
  return "unknown";
}

std::optional<ImuDatagram> decodeImuDatagram(std::span<const uint8_t> bytes, ImuDecodeError* err) {
  if (err) *err = ImuDecodeError::None;
  if (bytes.size() < kMinHeader) return fail(err, ImuDecodeError::TooShort);
  if (std::memcmp(bytes.data(), kImuMagic.data(), kImuMagic.size()) != 0)
    return fail(err, ImuDecodeError::BadMagic);
  if (bytes[kOffVersion] != kImuVersion) return fail(err, ImuDecodeError::BadVersion);
  const size_t length = get<uint16_t>(bytes, kOffLength);
  if (length != kImuDatagramBytes && length != kImuDatagramBytesWithTemp)
    return fail(err, ImuDecodeError::BadLength);
  if (bytes.size() < length) return fail(err, ImuDecodeError::TooShort);
  if (bytes.size() > length) return fail(err, ImuDecodeError::BadLength);  // trailing bytes: not our format
  if (crc32c(bytes.first(length - 4)) != get<uint32_t>(bytes, length - 4))
    return fail(err, ImuDecodeError::BadCrc);

  ImuDatagram d;
  d.status = get<uint16_t>(bytes, kOffStatus);
  d.seq = get<uint32_t>(bytes, kOffSeq);
  d.t_ns = get<int64_t>(bytes, kOffTime);
  for (size_t i = 0; i < 3; ++i) {
    d.gyro_radps[i] = get<float>(bytes, kOffGyro + 4 * i);
    d.acc_mps2[i] = get<float>(bytes, kOffAcc + 4 * i);
  }
  if (length == kImuDatagramBytesWithTemp) d.temp_degc = get<float>(bytes, kOffTemp);
  if (!allFinite(d)) return fail(err, ImuDecodeError::NonFinite);
  return d;
}

ImuSample toImuSample(const ImuDatagram& d) {
  ImuSample s;
  s.t_ns = d.t_ns;
  s.gyro_radps = Eigen::Vector3f(d.gyro_radps[0], d.gyro_radps[1], d.gyro_radps[2]).cast<double>();
  s.acc_mps2 = Eigen::Vector3f(d.acc_mps2[0], d.acc_mps2[1], d.acc_mps2[2]).cast<double>();
  return s;
}

ImuDatagram toImuDatagram(const ImuSample& s, uint32_t seq, uint16_t status) {
  ImuDatagram d;
  d.seq = seq;
  d.t_ns = s.t_ns;
  d.status = status;
  for (int i = 0; i < 3; ++i) {
    d.gyro_radps[static_cast<size_t>(i)] = static_cast<float>(s.gyro_radps[i]);
    d.acc_mps2[static_cast<size_t>(i)] = static_cast<float>(s.acc_mps2[i]);
  }
  return d;
}

std::optional<ImuSample> ImuStream::push(std::span<const uint8_t> bytes) {
  ImuDecodeError err = ImuDecodeError::None;
  const auto d = decodeImuDatagram(bytes, &err);
  if (!d) {
    ++stats_.received;
    ++stats_.malformed;
    ++stats_.decode_errors[static_cast<size_t>(err)];
    return std::nullopt;
  }
  return push(*d);
}

void ImuStream::startAt(const ImuDatagram& d) {
  newest_seq_ = d.seq;
  seen_ = 1;
}

std::optional<ImuSample> ImuStream::accept(const ImuDatagram& d) {
  consecutive_drops_ = 0;
  last_ = d;
  ++stats_.accepted;
  return toImuSample(d);
}

std::optional<ImuSample> ImuStream::push(const ImuDatagram& d) {
  ++stats_.received;
  if (!allFinite(d)) {  // the decoder rejects these already; a caller handing structs in gets the same rule
    ++stats_.malformed;
    ++stats_.decode_errors[static_cast<size_t>(ImuDecodeError::NonFinite)];
    return std::nullopt;
  }
  if (!last_) {
    startAt(d);
    return accept(d);
  }
  const bool time_advances = d.t_ns > last_->t_ns;
  // Signed distance in sequence space, modulo 2^32, so wrap-around at 0xFFFFFFFF is an ordinary step.
  const auto ahead = static_cast<int32_t>(d.seq - newest_seq_);

  if (ahead > 0) {
    const auto step = static_cast<uint32_t>(ahead);
    if (step > 1) {
      ++stats_.gaps;
      stats_.lost += step - 1;
    }
    seen_ = step >= 64 ? 1 : (seen_ << step) | 1;
    newest_seq_ = d.seq;
    if (time_advances) return accept(d);
    ++stats_.time_backwards;
  } else if (ahead == 0) {
    ++stats_.duplicates;
    return std::nullopt;
  } else {
    const auto back = static_cast<uint32_t>(-static_cast<int64_t>(ahead));
    if (time_advances || back > kRestartJump) {
      // Sequence restarted while time went on (or both jumped far): a new run of the same sender.
      ++stats_.restarts;
      startAt(d);
      return accept(d);
    }
    if (back < kReorderWindow) {
      const uint64_t bit = uint64_t{1} << back;
      if (seen_ & bit) {
        ++stats_.duplicates;
      } else {
        seen_ |= bit;
        ++stats_.reordered;
        if (stats_.lost > 0) --stats_.lost;  // it was counted lost when the gap opened
      }
      return std::nullopt;
    }
    ++stats_.too_old;
  }
  // Too old, or newer seq with time not advancing: dropped; persistent disagreement means resynchronise.
  if (++consecutive_drops_ >= kResyncAfter) {
    ++stats_.restarts;
    startAt(d);
    return accept(d);
  }
  return std::nullopt;
}

}  // namespace liwo
