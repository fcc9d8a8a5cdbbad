#include "liwo/tools/line_parser.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

namespace liwo::text {

namespace {
std::string where(const std::string& file, std::size_t line) {
  return line == 0 ? file : file + ":" + std::to_string(line);
}
}  // namespace

ParseError::ParseError(std::string file_in, std::size_t line_in, const std::string& message)
    : std::runtime_error(where(file_in, line_in) + ": " + message), file(std::move(file_in)), line(line_in) {}

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ParseError(path.string(), 0, "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw ParseError(path.string(), 0, "read error");
  return ss.str();
}

std::vector<std::string_view> splitFields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t i = 0;
  const std::size_t n = line.size();
  auto blank = [](char c) { return c == ' ' || c == '\t'; };
  while (i < n && blank(line[i])) ++i;
  if (i == n) return fields;
  while (true) {
    const std::size_t start = i;
    while (i < n && line[i] != ',' && !blank(line[i])) ++i;
    fields.push_back(line.substr(start, i - start));
    while (i < n && blank(line[i])) ++i;
    if (i == n) break;
    if (line[i] == ',') {
      ++i;
      while (i < n && blank(line[i])) ++i;
      if (i == n) {  // a trailing comma leaves an empty last field
        fields.emplace_back();
        break;
      }
    }
  }
  return fields;
}

bool parseDouble(std::string_view token, double& out) {
  if (token.empty()) return false;
  if (token.front() == '+') token.remove_prefix(1);
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (ec != std::errc() || ptr != token.data() + token.size() || !std::isfinite(v)) return false;
  out = v;
  return true;
}

bool parseInt64(std::string_view token, int64_t& out) {
  if (token.empty()) return false;
  if (token.front() == '+') token.remove_prefix(1);
  int64_t v = 0;
  const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (ec != std::errc() || ptr != token.data() + token.size()) return false;
  out = v;
  return true;
}

std::vector<Line> dataLines(std::string_view text) {
  std::vector<Line> lines;
  forEachDataLine(text, [&](const Line& l) { lines.push_back(l); });
  return lines;
}

void forEachDataLine(std::string_view text, const std::function<void(const Line&)>& fn) {
  Line line;
  std::size_t number = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = text.substr(pos, end - pos);
    pos = end + 1;
    ++number;
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    const std::size_t first = l.find_first_not_of(" \t");
    if (first == std::string_view::npos || l[first] == '#') continue;
    line.number = number;
    line.fields = splitFields(l);
    fn(line);
  }
}

void parseDoubles(const std::string& file, const Line& line, std::size_t first, std::size_t n, double* out) {
  if (line.fields.size() < first + n)
    throw ParseError(
        file, line.number,
        "expected at least " + std::to_string(first + n) + " fields, got " + std::to_string(line.fields.size()));
  for (std::size_t k = 0; k < n; ++k) {
    if (!parseDouble(line.fields[first + k], out[k]))
      throw ParseError(file, line.number,
                       "column " + std::to_string(first + k + 1) + ": not a finite number: '" +
                           std::string(line.fields[first + k].substr(0, 40)) + "'");
  }
}

}  // namespace liwo::text
