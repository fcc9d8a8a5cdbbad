#pragma once
// Strict parsing of the text files the tools read (TUM, dataset CSVs): every error names the file and line, so a
// user can open the file at the bad line instead of guessing.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace liwo::text {

// A malformed input file; what() is "FILE:LINE: message" (LINE omitted when 0, e.g. for a missing file).
struct ParseError : std::runtime_error {
  ParseError(std::string file, std::size_t line, const std::string& message);
  std::string file;
  std::size_t line = 0;
};

// The whole file as bytes; throws ParseError(file, 0, ...) when it cannot be opened or read.
std::string readFile(const std::filesystem::path& path);

// Fields of one line separated by commas and/or blanks; "a,,b" gives an empty middle field (which then fails to
// parse) so that a missing value is never silently skipped.
std::vector<std::string_view> splitFields(std::string_view line);

// The whole token as a finite double / an integer; false for anything else (trailing junk, nan, inf, empty).
bool parseDouble(std::string_view token, double& out);
bool parseInt64(std::string_view token, int64_t& out);

// One data line of a text file: its 1-based number and its fields.
struct Line {
  std::size_t number = 0;
  std::vector<std::string_view> fields;
};

// The data lines of `text`: blank lines and lines whose first non-blank character is '#' are skipped; a trailing
// '\r' (Windows line ends) is dropped. The views point into `text`.
std::vector<Line> dataLines(std::string_view text);

// The same, streamed: fn is called for each data line in order (no vector of all lines for large files).
void forEachDataLine(std::string_view text, const std::function<void(const Line&)>& fn);

// Parses fields[first, first+n) as doubles into out; throws ParseError naming the column on failure.
void parseDoubles(const std::string& file, const Line& line, std::size_t first, std::size_t n, double* out);

}  // namespace liwo::text
