#pragma once
// A tiny JSON writer (no parser): objects, arrays, strings escaped per RFC 8259, numbers in shortest round-trip
// form, non-finite numbers as null (JSON has no NaN). Enough for tool reports without a JSON library.
#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace liwo::json {

// Length of the valid UTF-8 sequence starting at s[i], or 0 when it is not valid (overlong, surrogate, >
// U+10FFFF).
inline std::size_t utf8SequenceLength(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  std::size_t n = 0;
  uint32_t cp = 0;
  if (c < 0x80) return 1;
  if ((c & 0xE0) == 0xC0)
    n = 2, cp = c & 0x1F;
  else if ((c & 0xF0) == 0xE0)
    n = 3, cp = c & 0x0F;
  else if ((c & 0xF8) == 0xF0)
    n = 4, cp = c & 0x07;
  else
    return 0;
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b(i + k) & 0x3F);
  }
  static constexpr uint32_t kMin[5] = {0, 0, 0x80, 0x800, 0x10000};
  if (cp < kMin[n] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

// The string as a quoted JSON string; invalid UTF-8 bytes become U+FFFD so the output is always valid JSON.
inline std::string quote(std::string_view s) {
  std::string out = "\"";
  for (std::size_t i = 0; i < s.size();) {
    const char c = s[i];
    switch (c) {
      case '"':
        out += "\\\"";
        ++i;
        continue;
      case '\\':
        out += "\\\\";
        ++i;
        continue;
      case '\n':
        out += "\\n";
        ++i;
        continue;
      case '\r':
        out += "\\r";
        ++i;
        continue;
      case '\t':
        out += "\\t";
        ++i;
        continue;
      case '\b':
        out += "\\b";
        ++i;
        continue;
      case '\f':
        out += "\\f";
        ++i;
        continue;
      default:
        break;
    }
    if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\u{:04x}", static_cast<unsigned>(static_cast<unsigned char>(c)));
      ++i;
      continue;
    }
    const std::size_t n = utf8SequenceLength(s, i);
    if (n == 0) {
      out += "\\ufffd";
      ++i;
      continue;
    }
    out.append(s.substr(i, n));
    i += n;
  }
  out += '"';
  return out;
}

// Shortest text that parses back to the same double; null for NaN and infinities.
inline std::string number(double v) {
  return std::isfinite(v) ? fmt::format("{}", v) : "null";
}

// Streaming writer with two-space indentation. Misuse (a value without a key inside an object, unbalanced
// end*) throws std::logic_error, so a broken report is a bug found in tests, not a file nobody can parse.
class Writer {
 public:
  Writer& beginObject() { return open('{', true); }
  Writer& endObject() { return close('}', true); }
  Writer& beginArray() { return open('[', false); }
  Writer& endArray() { return close(']', false); }

  Writer& key(std::string_view k) {
    if (stack_.empty() || !stack_.back().is_object || pending_key_)
      throw std::logic_error("json: key outside object");
    separate();
    out_ += quote(k);
    out_ += ": ";
    pending_key_ = true;
    return *this;
  }
  Writer& value(std::string_view s) { return raw(quote(s)); }
  Writer& value(const char* s) { return raw(quote(s)); }
  Writer& value(double v) { return raw(number(v)); }
  Writer& value(int64_t v) { return raw(std::to_string(v)); }
  Writer& value(uint64_t v) { return raw(std::to_string(v)); }
  Writer& value(int v) { return raw(std::to_string(v)); }
  Writer& value(bool b) { return raw(b ? "true" : "false"); }
  Writer& null() { return raw("null"); }
  template <typename T>
  Writer& field(std::string_view k, const T& v) {
    key(k);
    return value(v);
  }

  // The document; throws when objects or arrays are still open.
  std::string str() const {
    if (!stack_.empty() || out_.empty()) throw std::logic_error("json: document not complete");
    return out_ + "\n";
  }

 private:
  struct Level {
    bool is_object;
    bool empty = true;
  };

  void indent() {
    out_ += '\n';
    out_.append(2 * stack_.size(), ' ');
  }
  void separate() {
    if (!stack_.back().empty) out_ += ',';
    stack_.back().empty = false;
    indent();
  }
  void beforeValue() {
    if (stack_.empty()) {
      if (!out_.empty()) throw std::logic_error("json: second top-level value");
      return;
    }
    if (stack_.back().is_object) {
      if (!pending_key_) throw std::logic_error("json: object value without key");
      pending_key_ = false;
      return;
    }
    separate();
  }
  Writer& raw(const std::string& text) {
    beforeValue();
    out_ += text;
    return *this;
  }
  Writer& open(char c, bool is_object) {
    beforeValue();
    out_ += c;
    stack_.push_back({is_object});
    return *this;
  }
  Writer& close(char c, bool is_object) {
    if (stack_.empty() || stack_.back().is_object != is_object || pending_key_)
      throw std::logic_error("json: unbalanced close");
    const bool was_empty = stack_.back().empty;
    stack_.pop_back();
    if (!was_empty) indent();
    out_ += c;
    return *this;
  }

  std::string out_;
  std::vector<Level> stack_;
  bool pending_key_ = false;
};

}  // namespace liwo::json
