#pragma once
// DBC files (the CAN database format vehicle engineers already have): messages, signals, value tables, and
// decoding/encoding of signals in frames. Unsupported sections (CM_, BA_, ...) are skipped, never fatal.
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "liwo/drivers/can_frame.hpp"

namespace liwo {

enum class DbcByteOrder { Intel, Motorola };  // @1 little-endian, @0 big-endian
enum class DbcMux { None, Multiplexor, Multiplexed };

struct DbcSignal {
  std::string name;
  uint32_t start_bit = 0;   // Intel: LSB; Motorola: MSB, both in DBC "sawtooth" numbering (byte*8 + bit-in-byte)
  uint32_t bit_length = 1;  // 1..64
  DbcByteOrder order = DbcByteOrder::Intel;
  bool is_signed = false;
  double factor = 1.0, offset = 0.0;
  double min = 0.0, max = 0.0;
  std::string unit;
  DbcMux mux = DbcMux::None;
  bool also_multiplexor = false;          // "mNM": multiplexed and itself a multiplexor (extended multiplexing)
  uint32_t mux_value = 0;                 // for Multiplexed: the multiplexor value that selects this signal
  std::map<int64_t, std::string> values;  // VAL_ table, raw value -> description
};

struct DbcMessage {
  uint32_t id = 0;  // without the DBC's bit 31 extended marker
  bool extended = false;
  std::string name;
  uint32_t dlc = 0;  // bytes
  std::string transmitter;
  std::vector<DbcSignal> signals;
  const DbcSignal* signal(std::string_view name) const;
  const DbcSignal* multiplexor() const;  // the plain "M" signal, or nullptr
};

struct DbcDatabase {
  std::vector<DbcMessage> messages;
  const DbcMessage* message(uint32_t id, bool extended = false) const;
  const DbcMessage* message(std::string_view name) const;
};

// A malformed statement: names the file (or source label) and the 1-based line.
class DbcParseError : public std::runtime_error {
 public:
  DbcParseError(std::string source, int line, const std::string& what);
  const std::string& source() const { return source_; }
  int line() const { return line_; }

 private:
  std::string source_;
  int line_;
};

DbcDatabase parseDbc(std::string_view text, const std::string& source = "<dbc>");
DbcDatabase loadDbc(const std::filesystem::path& path);  // throws DbcParseError (also when unreadable)

// Raw bits of a signal (sign-extended if signed); nullopt when the signal reaches past frame.len.
std::optional<int64_t> dbcExtractRaw(const DbcSignal& s, const CanFrame& frame);
// Physical value raw*factor+offset; nullopt when the signal does not fit the frame.
std::optional<double> dbcDecode(const DbcSignal& s, const CanFrame& frame);
// As dbcDecode, but also nullopt when the signal is multiplexed and the frame's multiplexor selects another.
std::optional<double> dbcDecode(const DbcMessage& m, const DbcSignal& s, const CanFrame& frame);

// Writes raw bits into frame.data (len is not changed); false when the signal does not fit frame.len.
bool dbcInsertRaw(const DbcSignal& s, int64_t raw, CanFrame& frame);
// Rounds (physical-offset)/factor to the nearest raw value, clamping to the signal's range.
// Returns false when it had to clamp (or the signal does not fit); the clamped value is still written.
bool dbcEncode(const DbcSignal& s, double physical, CanFrame& frame);
// Nearest representable raw value of a physical one, clamped; `clamped` tells whether clamping happened.
int64_t dbcPhysicalToRaw(const DbcSignal& s, double physical, bool* clamped = nullptr);
// A zeroed frame of the message's id, extended flag and DLC, ready for dbcEncode.
CanFrame dbcEmptyFrame(const DbcMessage& m);

}  // namespace liwo
