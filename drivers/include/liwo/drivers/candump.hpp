#pragma once
// candump log files ("candump -l" / "-L" format, what canplayer replays), one frame per line:
//   (1436509052.249713) can0 123#DEADBEEF      classic, 3 hex digit standard id or 8 hex digit extended id
//   (1436509052.249713) can0 123#R  / 123#R4   remote request (optionally with its length)
//   (1436509052.249713) can0 123##1DEADBEEF    CAN FD: '##', one flags hex nibble, then data
//   (1436509052.249713) can0 20000080#0000...  error frame: 8 digits with CAN_ERR_FLAG 0x20000000
// A bad line is an error with its line number; the reader counts it and carries on.
#include <cstdint>
#include <istream>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "liwo/drivers/can_frame.hpp"

namespace liwo {

struct CandumpRecord {
  CanFrame frame;
  std::string iface;
};

// Parses one line (without the newline). On failure returns false and, if given, sets *error to the reason.
bool parseCandumpLine(std::string_view line, CandumpRecord& out, std::string* error = nullptr);
// One line that candump writes and canplayer accepts (no newline). Times are written in microseconds
// (truncated); negative times are written as 0.
std::string formatCandumpLine(const CanFrame& frame, std::string_view iface);

struct CandumpLineError {
  int64_t line = 0;
  std::string message;
};

class CandumpReader {
 public:
  explicit CandumpReader(std::istream& in) : in_(in) {}
  // The next well-formed frame; false at end of input. Bad lines are counted and skipped.
  bool next(CandumpRecord& out);
  int64_t lineNumber() const { return line_; }
  int64_t frameCount() const { return frames_; }
  int64_t errorCount() const { return error_count_; }
  // The first kMaxKeptErrors errors, each with its line number.
  const std::vector<CandumpLineError>& errors() const { return errors_; }
  static constexpr size_t kMaxKeptErrors = 100;

 private:
  std::istream& in_;
  std::string buf_;
  int64_t line_ = 0, frames_ = 0, error_count_ = 0;
  std::vector<CandumpLineError> errors_;
};

class CandumpWriter {
 public:
  explicit CandumpWriter(std::ostream& out) : out_(out) {}
  void write(const CanFrame& frame, std::string_view iface) { out_ << formatCandumpLine(frame, iface) << '\n'; }

 private:
  std::ostream& out_;
};

}  // namespace liwo
