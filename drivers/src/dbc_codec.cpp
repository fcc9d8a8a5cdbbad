// Signal bits <-> frame bytes. DBC numbers bits "sawtooth": bit b is bit (b % 8) of byte (b / 8), bit 0 the LSB.
// Intel signals start at their LSB and grow upwards; Motorola signals start at their MSB and continue with the
// next lower bit, wrapping from bit 0 of a byte to bit 7 of the following byte.
#include <algorithm>
#include <cmath>

#include "liwo/drivers/dbc.hpp"

namespace liwo {
namespace {

// Bytes a signal occupies, counted from data[0]: the frame must be at least this long.
uint32_t bytesNeeded(const DbcSignal& s) {
  if (s.order == DbcByteOrder::Intel) return (s.start_bit + s.bit_length - 1) / 8 + 1;
  const uint32_t msb_linear = (s.start_bit / 8) * 8 + (7 - s.start_bit % 8);  // big-endian bit stream index
  return (msb_linear + s.bit_length - 1) / 8 + 1;
}

uint64_t lowMask(uint32_t n) {
  return n >= 64 ? ~uint64_t{0} : (uint64_t{1} << n) - 1;
}

uint64_t extractBits(const DbcSignal& s, const uint8_t* data) {
  uint64_t raw = 0;
  uint32_t got = 0;
  uint32_t pos = s.start_bit;
  if (s.order == DbcByteOrder::Intel) {
    while (got < s.bit_length) {
      const uint32_t bit = pos % 8;
      const uint32_t take = std::min(8 - bit, s.bit_length - got);
      const uint64_t v = (uint64_t{data[pos / 8]} >> bit) & lowMask(take);
      raw |= v << got;
      got += take;
      pos += take;
    }
  } else {
    while (got < s.bit_length) {
      const uint32_t byte = pos / 8, bit = pos % 8;
      const uint32_t take = std::min(bit + 1, s.bit_length - got);  // bits [bit-take+1, bit] of this byte
      const uint64_t v = (uint64_t{data[byte]} >> (bit + 1 - take)) & lowMask(take);
      raw = take >= 64 ? v : (raw << take) | v;
      got += take;
      pos = (byte + 1) * 8 + 7;
    }
  }
  return raw;
}

void insertBits(const DbcSignal& s, uint64_t raw, uint8_t* data) {
  uint32_t done = 0;
  uint32_t pos = s.start_bit;
  if (s.order == DbcByteOrder::Intel) {
    while (done < s.bit_length) {
      const uint32_t bit = pos % 8;
      const uint32_t take = std::min(8 - bit, s.bit_length - done);
      const auto m = static_cast<uint8_t>(lowMask(take) << bit);
      const auto v = static_cast<uint8_t>(((raw >> done) & lowMask(take)) << bit);
      data[pos / 8] = static_cast<uint8_t>((data[pos / 8] & ~m) | v);
      done += take;
      pos += take;
    }
  } else {
    while (done < s.bit_length) {
      const uint32_t byte = pos / 8, bit = pos % 8;
      const uint32_t take = std::min(bit + 1, s.bit_length - done);
      const uint32_t shift = s.bit_length - done - take;  // these are the next-most-significant bits of raw
      const uint32_t lsb = bit + 1 - take;
      const auto m = static_cast<uint8_t>(lowMask(take) << lsb);
      const auto v = static_cast<uint8_t>(((raw >> shift) & lowMask(take)) << lsb);
      data[byte] = static_cast<uint8_t>((data[byte] & ~m) | v);
      done += take;
      pos = (byte + 1) * 8 + 7;
    }
  }
}

double rawToPhysical(const DbcSignal& s, int64_t raw) {
  const double r = s.is_signed ? static_cast<double>(raw) : static_cast<double>(static_cast<uint64_t>(raw));
  return r * s.factor + s.offset;
}

bool fits(const DbcSignal& s, const CanFrame& f) {
  return f.len <= f.data.size() && bytesNeeded(s) <= f.len;
}

}  // namespace

std::optional<int64_t> dbcExtractRaw(const DbcSignal& s, const CanFrame& frame) {
  if (!fits(s, frame) || s.bit_length < 1 || s.bit_length > 64) return std::nullopt;
  uint64_t raw = extractBits(s, frame.data.data());
  if (s.is_signed && s.bit_length < 64 && ((raw >> (s.bit_length - 1)) & 1u)) raw |= ~lowMask(s.bit_length);
  return static_cast<int64_t>(raw);  // two's complement bits (C++20 defines this conversion)
}

std::optional<double> dbcDecode(const DbcSignal& s, const CanFrame& frame) {
  const auto raw = dbcExtractRaw(s, frame);
  if (!raw) return std::nullopt;
  return rawToPhysical(s, *raw);
}

std::optional<double> dbcDecode(const DbcMessage& m, const DbcSignal& s, const CanFrame& frame) {
  if (s.mux == DbcMux::Multiplexed) {
    const DbcSignal* mux = m.multiplexor();
    if (mux == nullptr) return std::nullopt;
    const auto sel = dbcExtractRaw(*mux, frame);
    if (!sel || static_cast<uint64_t>(*sel) != s.mux_value) return std::nullopt;
  }
  return dbcDecode(s, frame);
}

bool dbcInsertRaw(const DbcSignal& s, int64_t raw, CanFrame& frame) {
  if (!fits(s, frame) || s.bit_length < 1 || s.bit_length > 64) return false;
  insertBits(s, static_cast<uint64_t>(raw), frame.data.data());
  return true;
}

int64_t dbcPhysicalToRaw(const DbcSignal& s, double physical, bool* clamped) {
  const double x = std::round((physical - s.offset) / s.factor);
  const uint32_t n = std::clamp<uint32_t>(s.bit_length, 1, 64);
  bool c = false;
  int64_t raw = 0;
  if (s.is_signed) {
    const double lo = -std::ldexp(1.0, static_cast<int>(n) - 1);  // exactly representable
    const double hi_excl = std::ldexp(1.0, static_cast<int>(n) - 1);
    const auto hi = static_cast<int64_t>(lowMask(n - 1));
    if (std::isnan(x)) {
      c = true;
    } else if (x < lo) {
      raw = static_cast<int64_t>(lo);
      c = true;
    } else if (x >= hi_excl) {
      raw = hi;
      c = true;
    } else {
      raw = static_cast<int64_t>(x);
    }
  } else {
    const double hi_excl = std::ldexp(1.0, static_cast<int>(n));
    if (std::isnan(x) || x < 0.0) {
      c = true;
    } else if (x >= hi_excl) {
      raw = static_cast<int64_t>(lowMask(n));
      c = true;
    } else {
      raw = static_cast<int64_t>(static_cast<uint64_t>(x));
    }
  }
  if (clamped != nullptr) *clamped = c;
  return raw;
}

bool dbcEncode(const DbcSignal& s, double physical, CanFrame& frame) {
  bool clamped = false;
  const int64_t raw = dbcPhysicalToRaw(s, physical, &clamped);
  return dbcInsertRaw(s, raw, frame) && !clamped;
}

CanFrame dbcEmptyFrame(const DbcMessage& m) {
  CanFrame f;
  f.id = m.id;
  f.extended = m.extended;
  f.fd = m.dlc > 8;
  f.len = static_cast<uint8_t>(std::min<uint32_t>(m.dlc, 64));
  return f;
}

}  // namespace liwo
