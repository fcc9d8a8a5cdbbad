// candump log lines: a strict hand-written parser (times kept exact in integer nanoseconds) and its writer.
#include "liwo/drivers/candump.hpp"

#include <cstdio>

namespace liwo {
namespace {

constexpr uint32_t kCanErrFlag = 0x20000000u;  // CAN_ERR_FLAG in can-utils' 8-digit ids
constexpr size_t kMaxIfaceLen = 15;            // IFNAMSIZ - 1

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool isBlank(char c) {
  return c == ' ' || c == '\t';
}

bool fail(std::string* error, const char* why) {
  if (error != nullptr) *error = why;
  return false;
}

// "(sec.frac)" with 1..9 fraction digits -> nanoseconds, without going through floating point.
bool parseTime(std::string_view s, size_t& i, int64_t& t_ns, std::string* error) {
  if (i >= s.size() || s[i] != '(') return fail(error, "expected '(' starting the timestamp");
  ++i;
  int64_t sec = 0;
  size_t digits = 0;
  while (i < s.size() && s[i] >= '0' && s[i] <= '9') {
    if (++digits > 10) return fail(error, "timestamp seconds too large");
    sec = sec * 10 + (s[i++] - '0');
  }
  if (digits == 0) return fail(error, "expected timestamp seconds");
  if (sec > 9223372035) return fail(error, "timestamp seconds too large");  // t_ns must fit in int64
  if (i >= s.size() || s[i] != '.') return fail(error, "expected '.' in the timestamp");
  ++i;
  int64_t frac = 0;
  size_t fdigits = 0;
  while (i < s.size() && s[i] >= '0' && s[i] <= '9') {
    if (++fdigits > 9) return fail(error, "timestamp has more than 9 fraction digits");
    frac = frac * 10 + (s[i++] - '0');
  }
  if (fdigits == 0) return fail(error, "expected timestamp fraction");
  for (size_t k = fdigits; k < 9; ++k) frac *= 10;
  if (i >= s.size() || s[i] != ')') return fail(error, "expected ')' closing the timestamp");
  ++i;
  t_ns = sec * 1000000000 + frac;
  return true;
}

// Hex byte pairs (optionally separated by '.') until the end of the token, at most max_len bytes.
bool parseData(std::string_view tok, size_t& i, size_t max_len, CanFrame& f, std::string* error) {
  size_t n = 0;
  while (i < tok.size() && tok[i] != '_') {
    if (tok[i] == '.') {
      ++i;
      continue;
    }
    const int hi = hexValue(tok[i]);
    const int lo = i + 1 < tok.size() ? hexValue(tok[i + 1]) : -1;
    if (hi < 0 || lo < 0) return fail(error, "data must be pairs of hex digits");
    if (n >= max_len)
      return fail(error, max_len == 8 ? "more than 8 data bytes in a classic frame"
                                      : "more than 64 data bytes in a CAN FD frame");
    f.data[n++] = static_cast<uint8_t>(hi * 16 + lo);
    i += 2;
  }
  f.len = static_cast<uint8_t>(n);
  return true;
}

bool parseFrameToken(std::string_view tok, CanFrame& f, std::string* error) {
  size_t hash = tok.find('#');
  if (hash == std::string_view::npos) return fail(error, "expected ID#DATA");
  uint32_t id = 0;
  for (size_t k = 0; k < hash; ++k) {
    const int v = hexValue(tok[k]);
    if (v < 0) return fail(error, "CAN id must be hex digits");
    id = id * 16 + static_cast<uint32_t>(v);
  }
  if (hash == 3) {
    if (id > kCanSffMask) return fail(error, "standard CAN id above 0x7FF");
  } else if (hash == 8) {
    if (id & kCanErrFlag) {
      if (id & ~(kCanErrFlag | kCanEffMask)) return fail(error, "error frame id has unknown flag bits");
      f.error = true;
      id &= kCanEffMask;
    } else if (id > kCanEffMask) {
      return fail(error, "extended CAN id above 0x1FFFFFFF");
    } else {
      f.extended = true;
    }
  } else {
    return fail(error, "CAN id must have 3 (standard) or 8 (extended) hex digits");
  }
  f.id = id;
  size_t i = hash + 1;
  if (i < tok.size() && tok[i] == '#') {  // CAN FD
    if (f.error) return fail(error, "error frames cannot be CAN FD");
    ++i;
    const int flags = i < tok.size() ? hexValue(tok[i]) : -1;
    if (flags < 0) return fail(error, "CAN FD frame needs a flags hex digit after '##'");
    ++i;
    f.fd = true;
    f.fd_flags = static_cast<uint8_t>(flags);
    if (!parseData(tok, i, 64, f, error)) return false;
  } else if (i < tok.size() && (tok[i] == 'R' || tok[i] == 'r')) {
    if (f.error) return fail(error, "error frames cannot be remote requests");
    ++i;
    f.rtr = true;
    f.len = 0;
    if (i < tok.size()) {
      if (tok[i] < '0' || tok[i] > '8') return fail(error, "remote request length must be 0..8");
      f.len = static_cast<uint8_t>(tok[i++] - '0');
    }
  } else {
    if (!parseData(tok, i, 8, f, error)) return false;
  }
  if (i < tok.size()) {  // "_X": a raw DLC 9..F on an 8-byte classic frame (len8_dlc); accepted, not kept
    if (tok[i] != '_' || f.fd || f.rtr || f.len != 8 || i + 2 != tok.size() || hexValue(tok[i + 1]) < 9)
      return fail(error, "unexpected characters after the data");
    i += 2;
  }
  return true;
}

}  // namespace

bool parseCandumpLine(std::string_view line, CandumpRecord& out, std::string* error) {
  while (!line.empty() && (isBlank(line.back()) || line.back() == '\r' || line.back() == '\n'))
    line.remove_suffix(1);
  size_t i = 0;
  while (i < line.size() && isBlank(line[i])) ++i;
  CanFrame f;
  if (!parseTime(line, i, f.t_ns, error)) return false;
  if (i >= line.size() || !isBlank(line[i])) return fail(error, "expected a blank after the timestamp");
  while (i < line.size() && isBlank(line[i])) ++i;
  const size_t ib = i;
  while (i < line.size() && !isBlank(line[i])) ++i;
  const std::string_view iface = line.substr(ib, i - ib);
  if (iface.empty()) return fail(error, "expected an interface name");
  if (iface.size() > kMaxIfaceLen) return fail(error, "interface name longer than 15 characters");
  while (i < line.size() && isBlank(line[i])) ++i;
  const size_t fb = i;
  while (i < line.size() && !isBlank(line[i])) ++i;
  const std::string_view tok = line.substr(fb, i - fb);
  if (tok.empty()) return fail(error, "expected ID#DATA after the interface");
  if (!parseFrameToken(tok, f, error)) return false;
  while (i < line.size() && isBlank(line[i])) ++i;
  // "candump -x -L" appends the direction, R (received) or T (transmitted).
  if (i < line.size() && !(i + 1 == line.size() && (line[i] == 'R' || line[i] == 'T')))
    return fail(error, "unexpected text after the frame");
  out.frame = f;
  out.iface.assign(iface);
  return true;
}

std::string formatCandumpLine(const CanFrame& frame, std::string_view iface) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  const int64_t t_us = frame.t_ns > 0 ? frame.t_ns / 1000 : 0;
  char head[48];
  std::snprintf(head, sizeof head, "(%010lld.%06lld) ", static_cast<long long>(t_us / 1000000),
                static_cast<long long>(t_us % 1000000));
  std::string s(head);
  s.append(iface);
  s += ' ';
  char id[16];
  if (frame.error) {
    std::snprintf(id, sizeof id, "%08X", (frame.id & kCanEffMask) | kCanErrFlag);
  } else if (frame.extended) {
    std::snprintf(id, sizeof id, "%08X", frame.id & kCanEffMask);
  } else {
    std::snprintf(id, sizeof id, "%03X", frame.id & kCanSffMask);
  }
  s += id;
  s += '#';
  if (frame.rtr && !frame.fd && !frame.error) {
    s += 'R';
    if (frame.len > 0) s += static_cast<char>('0' + (frame.len > 8 ? 8 : frame.len));
    return s;
  }
  size_t len = frame.len;
  if (frame.fd && !frame.error) {
    s += '#';
    s += kHex[frame.fd_flags & 0xF];
    if (len > 64) len = 64;
  } else if (len > 8) {
    len = 8;
  }
  for (size_t k = 0; k < len; ++k) {
    s += kHex[frame.data[k] >> 4];
    s += kHex[frame.data[k] & 0xF];
  }
  return s;
}

bool CandumpReader::next(CandumpRecord& out) {
  std::string why;
  while (std::getline(in_, buf_)) {
    ++line_;
    bool blank = true;
    for (char c : buf_) blank = blank && (isBlank(c) || c == '\r');
    if (blank) continue;
    if (parseCandumpLine(buf_, out, &why)) {
      ++frames_;
      return true;
    }
    ++error_count_;
    if (errors_.size() < kMaxKeptErrors) errors_.push_back({line_, why});
  }
  return false;
}

}  // namespace liwo
