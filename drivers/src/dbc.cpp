// DBC parser: line oriented, because DBC files are written one statement per line; only quoted strings (CM_)
// may continue on the next lines. BO_/SG_/VAL_ are understood; other statements are skipped.
#include "liwo/drivers/dbc.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

namespace liwo {

DbcParseError::DbcParseError(std::string source, int line, const std::string& what)
    : std::runtime_error(source + ":" + std::to_string(line) + ": " + what),
      source_(std::move(source)),
      line_(line) {}

const DbcSignal* DbcMessage::signal(std::string_view n) const {
  for (const auto& s : signals)
    if (s.name == n) return &s;
  return nullptr;
}

const DbcSignal* DbcMessage::multiplexor() const {
  for (const auto& s : signals)
    if (s.mux == DbcMux::Multiplexor) return &s;
  return nullptr;
}

const DbcMessage* DbcDatabase::message(uint32_t id, bool extended) const {
  for (const auto& m : messages)
    if (m.id == id && m.extended == extended) return &m;
  return nullptr;
}

const DbcMessage* DbcDatabase::message(std::string_view name) const {
  for (const auto& m : messages)
    if (m.name == name) return &m;
  return nullptr;
}

namespace {

bool isIdentStart(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_';
}
bool isIdentChar(char c) {
  return isIdentStart(c) || (c >= '0' && c <= '9');
}
bool isSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

// A cursor over one statement's text; every failure throws with the statement's line.
class Cursor {
 public:
  Cursor(std::string_view text, const std::string& source, int line) : t_(text), source_(source), line_(line) {}

  [[noreturn]] void fail(const std::string& what) const { throw DbcParseError(source_, line_, what); }
  void skipSpace() {
    while (i_ < t_.size() && isSpace(t_[i_])) ++i_;
  }
  bool atEnd() {
    skipSpace();
    return i_ >= t_.size();
  }
  char peek() {
    skipSpace();
    return i_ < t_.size() ? t_[i_] : '\0';
  }
  bool accept(char c) {
    if (peek() != c) return false;
    ++i_;
    return true;
  }
  void expect(char c, const char* where) {
    if (!accept(c)) fail(std::string("expected '") + c + "' " + where);
  }
  std::string ident(const char* what) {
    skipSpace();
    const size_t b = i_;
    if (i_ >= t_.size() || !isIdentStart(t_[i_])) fail(std::string("expected ") + what);
    while (i_ < t_.size() && isIdentChar(t_[i_])) ++i_;
    return std::string(t_.substr(b, i_ - b));
  }
  uint64_t unsignedNumber(const char* what) {
    skipSpace();
    uint64_t v = 0;
    const auto [p, ec] = std::from_chars(t_.data() + i_, t_.data() + t_.size(), v);
    if (ec != std::errc() || p == t_.data() + i_) fail(std::string("expected unsigned integer for ") + what);
    i_ = static_cast<size_t>(p - t_.data());
    return v;
  }
  int64_t signedNumber(const char* what) {
    skipSpace();
    int64_t v = 0;
    const auto [p, ec] = std::from_chars(t_.data() + i_, t_.data() + t_.size(), v);
    if (ec != std::errc() || p == t_.data() + i_) fail(std::string("expected integer for ") + what);
    i_ = static_cast<size_t>(p - t_.data());
    return v;
  }
  double realNumber(const char* what) {
    skipSpace();
    size_t b = i_;
    if (b < t_.size() && t_[b] == '+') ++b;  // from_chars rejects a leading '+', DBC writers emit it
    double v = 0.0;
    const auto [p, ec] = std::from_chars(t_.data() + b, t_.data() + t_.size(), v);
    if (ec != std::errc() || p == t_.data() + b || !std::isfinite(v))
      fail(std::string("expected number for ") + what);
    i_ = static_cast<size_t>(p - t_.data());
    return v;
  }
  std::string quoted(const char* what) {
    if (!accept('"')) fail(std::string("expected quoted ") + what);
    const size_t b = i_;
    while (i_ < t_.size() && t_[i_] != '"') ++i_;
    if (i_ >= t_.size()) fail(std::string("unterminated string in ") + what);
    return std::string(t_.substr(b, i_++ - b));
  }
  std::string_view rest() {
    skipSpace();
    return t_.substr(i_);
  }

 private:
  std::string_view t_;
  const std::string& source_;
  int line_;
  size_t i_ = 0;
};

constexpr uint64_t kDbcExtendedFlag = 0x80000000u;
constexpr std::string_view kIndependentSignals = "3221225472 VECTOR__INDEPENDENT_SIG_MSG";

DbcMessage parseMessage(Cursor& c) {
  DbcMessage m;
  const uint64_t raw_id = c.unsignedNumber("message id");
  if (raw_id & kDbcExtendedFlag) {
    m.extended = true;
    m.id = static_cast<uint32_t>(raw_id & ~kDbcExtendedFlag);
    if (raw_id > 0xFFFFFFFFu || m.id > kCanEffMask) c.fail("extended message id out of range");
  } else {
    m.id = static_cast<uint32_t>(raw_id);
    // Some tools write 29-bit ids without the flag; accept them as extended.
    if (raw_id > kCanEffMask) c.fail("message id out of range");
    if (m.id > kCanSffMask) m.extended = true;
  }
  m.name = c.ident("message name");
  c.expect(':', "after message name");
  const uint64_t dlc = c.unsignedNumber("message size");
  if (dlc > 64) c.fail("message size larger than 64 bytes");
  m.dlc = static_cast<uint32_t>(dlc);
  if (!c.atEnd()) m.transmitter = c.ident("transmitter");
  return m;
}

DbcSignal parseSignal(Cursor& c) {
  DbcSignal s;
  s.name = c.ident("signal name");
  if (c.peek() != ':') {  // multiplexing indicator: M, mN or mNM
    const std::string mux = c.ident("multiplexer indicator");
    if (mux == "M") {
      s.mux = DbcMux::Multiplexor;
    } else if (mux.size() >= 2 && mux[0] == 'm' && mux[1] >= '0' && mux[1] <= '9') {
      size_t k = 1;
      uint64_t v = 0;
      while (k < mux.size() && mux[k] >= '0' && mux[k] <= '9') {
        v = v * 10 + static_cast<uint64_t>(mux[k++] - '0');
        if (v > 0xFFFFFFFFu) c.fail("multiplexer value out of range");
      }
      if (k < mux.size() && !(k + 1 == mux.size() && mux[k] == 'M')) c.fail("bad multiplexer indicator " + mux);
      s.mux = DbcMux::Multiplexed;
      s.mux_value = static_cast<uint32_t>(v);
      s.also_multiplexor = k < mux.size();
    } else {
      c.fail("bad multiplexer indicator " + mux);
    }
  }
  c.expect(':', "after signal name");
  const uint64_t start = c.unsignedNumber("start bit");
  c.expect('|', "after start bit");
  const uint64_t len = c.unsignedNumber("bit length");
  c.expect('@', "after bit length");
  const char order = c.peek();
  if (order != '0' && order != '1') c.fail("byte order must be @0 (Motorola) or @1 (Intel)");
  c.accept(order);
  s.order = order == '1' ? DbcByteOrder::Intel : DbcByteOrder::Motorola;
  if (c.accept('-')) {
    s.is_signed = true;
  } else if (!c.accept('+')) {
    c.fail("expected '+' or '-' after byte order");
  }
  if (len < 1 || len > 64) c.fail("bit length must be 1..64");
  if (start >= 512) c.fail("start bit beyond 64 bytes");
  s.start_bit = static_cast<uint32_t>(start);
  s.bit_length = static_cast<uint32_t>(len);
  // The signal must end inside 64 bytes: Intel grows upwards from the LSB, Motorola downwards in byte order.
  const uint64_t last =
      s.order == DbcByteOrder::Intel ? start + len - 1 : (start / 8) * 8 + (7 - start % 8) + len - 1;
  if (last >= 512) c.fail("signal reaches beyond 64 bytes");
  c.expect('(', "before factor");
  s.factor = c.realNumber("factor");
  c.expect(',', "between factor and offset");
  s.offset = c.realNumber("offset");
  c.expect(')', "after offset");
  if (s.factor == 0.0) c.fail("factor must not be zero");
  c.expect('[', "before minimum");
  s.min = c.realNumber("minimum");
  c.expect('|', "between minimum and maximum");
  s.max = c.realNumber("maximum");
  c.expect(']', "after maximum");
  s.unit = c.quoted("unit");
  return s;  // receivers follow; we do not need them
}

// VAL_ <id> <signal> (<int> "<text>")* ;   Unknown message or signal: ignored, as other tools do.
void parseValueTable(Cursor& c, DbcDatabase& db) {
  if (!std::isdigit(static_cast<unsigned char>(c.peek()))) return;  // VAL_ of an environment variable
  const uint64_t raw_id = c.unsignedNumber("message id");
  const std::string sig = c.ident("signal name");
  std::map<int64_t, std::string> values;
  while (!c.atEnd() && c.peek() != ';') {
    const int64_t v = c.signedNumber("value");
    values[v] = c.quoted("value description");
  }
  const bool ext = (raw_id & kDbcExtendedFlag) != 0 || raw_id > kCanSffMask;
  const auto id = static_cast<uint32_t>(raw_id & kCanEffMask);
  for (auto& m : db.messages)
    if (m.id == id && m.extended == ext)
      for (auto& s : m.signals)
        if (s.name == sig) s.values = values;
}

}  // namespace

DbcDatabase parseDbc(std::string_view text, const std::string& source) {
  DbcDatabase db;
  DbcMessage* current = nullptr;
  DbcMessage
      discarded;  // Vector's VECTOR__INDEPENDENT_SIG_MSG pseudo message: its signals are parsed, then dropped
  bool in_ns_list = false;                                // the "NS_ :" block lists keywords on indented lines
  size_t pos = text.starts_with("\xEF\xBB\xBF") ? 3 : 0;  // UTF-8 byte order mark from Windows editors
  int line_no = 0;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    std::string_view line = text.substr(pos, eol - pos);
    const int start_line = ++line_no;
    pos = eol + 1;

    size_t b = 0;
    while (b < line.size() && isSpace(line[b])) ++b;
    const bool indented = b > 0;
    if (b == line.size()) continue;
    if (in_ns_list && indented) continue;
    in_ns_list = false;
    if (line.compare(b, 2, "//") == 0) continue;
    if (!isIdentStart(line[b])) throw DbcParseError(source, start_line, "expected a keyword");
    size_t e = b;
    while (e < line.size() && isIdentChar(line[e])) ++e;
    const std::string_view keyword = line.substr(b, e - b);

    // A statement may continue over following lines while a quoted string is open.
    size_t quotes = 0;
    for (char ch : line) quotes += ch == '"';
    std::string joined;
    if (quotes % 2 == 1) {
      joined.assign(line);
      while (quotes % 2 == 1) {
        if (pos >= text.size()) throw DbcParseError(source, start_line, "unterminated string");
        eol = text.find('\n', pos);
        if (eol == std::string_view::npos) eol = text.size();
        const std::string_view more = text.substr(pos, eol - pos);
        ++line_no;
        pos = eol + 1;
        for (char ch : more) quotes += ch == '"';
        joined += '\n';
        joined += more;
      }
      line = joined;
    }
    Cursor c(line.substr(e), source, start_line);

    if (keyword == "BO_") {
      if (c.rest().starts_with(kIndependentSignals)) {
        discarded = DbcMessage{};
        current = &discarded;
        continue;
      }
      DbcMessage m = parseMessage(c);
      if (db.message(m.id, m.extended) != nullptr)
        c.fail("duplicate message id " + std::to_string(m.id) + " (" + m.name + ")");
      db.messages.push_back(std::move(m));
      current = &db.messages.back();
    } else if (keyword == "SG_") {
      if (current == nullptr) c.fail("SG_ outside a BO_ block");
      DbcSignal s = parseSignal(c);
      if (current->signal(s.name) != nullptr) c.fail("duplicate signal " + s.name + " in " + current->name);
      current->signals.push_back(std::move(s));
    } else if (keyword == "VAL_") {
      parseValueTable(c, db);
      current = nullptr;
    } else if (keyword == "NS_") {
      in_ns_list = true;
      current = nullptr;
    } else {
      current = nullptr;  // VERSION, BS_, BU_, CM_, BA_*, SIG_VALTYPE_, ...: not needed for decoding
    }
  }
  return db;
}

DbcDatabase loadDbc(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DbcParseError(path.string(), 0, "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parseDbc(ss.str(), path.string());
}

}  // namespace liwo
