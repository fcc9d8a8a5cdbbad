// Fuzz candump line parsing: any accepted line must format back to a line that parses to the same frame
// (times truncated to microseconds), and the reader must survive any byte stream.
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>
#include <string_view>

#include "liwo/drivers/candump.hpp"

namespace {

bool sameFrame(const liwo::CanFrame& a, const liwo::CanFrame& b) {
  return a.id == b.id && a.extended == b.extended && a.fd == b.fd && a.rtr == b.rtr && a.error == b.error &&
         a.fd_flags == b.fd_flags && a.len == b.len && (a.rtr || a.data == b.data);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  size_t pos = 0;
  while (pos <= text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    liwo::CandumpRecord r;
    std::string why;
    if (liwo::parseCandumpLine(text.substr(pos, eol - pos), r, &why)) {
      const std::string line = liwo::formatCandumpLine(r.frame, r.iface);
      liwo::CandumpRecord back;
      if (!liwo::parseCandumpLine(line, back, &why)) std::abort();
      if (!sameFrame(r.frame, back.frame) || back.iface != r.iface) std::abort();
      if (back.frame.t_ns != r.frame.t_ns / 1000 * 1000) std::abort();
    } else if (why.empty()) {
      std::abort();  // every rejection has a reason
    }
    pos = eol + 1;
  }
  std::istringstream in{std::string(text)};
  liwo::CandumpReader reader(in);
  liwo::CandumpRecord r;
  while (reader.next(r)) {
  }
  if (reader.errors().size() > liwo::CandumpReader::kMaxKeptErrors) std::abort();
  return 0;
}
