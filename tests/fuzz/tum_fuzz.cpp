// TUM parser on arbitrary bytes: it must either return poses with finite values, unit quaternions and strictly
// increasing times, or throw text::ParseError — never crash or accept garbage.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "liwo/tools/line_parser.hpp"
#include "liwo/tools/trajectory.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const liwo::eval::Trajectory t = liwo::eval::parseTum(text, "fuzz.tum");
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (!std::isfinite(t[i].t_s) || !t[i].p.allFinite() || std::abs(t[i].q.norm() - 1.0) > 1e-9) std::abort();
      if (i > 0 && !(t[i].t_s > t[i - 1].t_s)) std::abort();
    }
    if (t.size() >= 2) {
      const auto a = liwo::eval::associate(t, t, 1.0);
      if (a.gt.size() + a.unmatched != t.size()) std::abort();
    }
  } catch (const liwo::text::ParseError&) {
  }
  return 0;
}
