// Fuzz the DBC parser with arbitrary text, then decode/encode every parsed signal on a frame made from the
// input: extraction must round-trip through insertion, and nothing may read outside the frame.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "liwo/drivers/dbc.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  liwo::DbcDatabase db;
  try {
    db = liwo::parseDbc(text, "fuzz.dbc");
  } catch (const liwo::DbcParseError&) {
    return 0;
  }
  liwo::CanFrame f;
  f.len = static_cast<uint8_t>(size % 65);
  for (size_t k = 0; k < f.data.size() && k < size; ++k) f.data[k] = data[size - 1 - k];
  for (const auto& m : db.messages) {
    for (const auto& s : m.signals) {
      (void)liwo::dbcDecode(m, s, f);
      const auto raw = liwo::dbcExtractRaw(s, f);
      if (!raw) continue;
      liwo::CanFrame g = f;
      if (!liwo::dbcInsertRaw(s, *raw, g) || g.data != f.data) std::abort();  // re-inserting changes nothing
      const auto again = liwo::dbcExtractRaw(s, g);
      if (!again || *again != *raw) std::abort();
      const double phys = *liwo::dbcDecode(s, f);
      (void)liwo::dbcEncode(s, phys, g);
      (void)liwo::dbcEncode(s, -phys * 1e300, g);
    }
  }
  return 0;
}
