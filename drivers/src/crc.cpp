#include "liwo/drivers/crc.hpp"

#include <array>

namespace liwo {
namespace {

constexpr uint32_t kPolyReflected = 0x82F63B78u;

// Slicing-by-1 table, built at compile time: entry i is the CRC of byte i.
constexpr std::array<uint32_t, 256> makeTable() {
  std::array<uint32_t, 256> table{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ kPolyReflected : c >> 1;
    table[i] = c;
  }
  return table;
}

constexpr std::array<uint32_t, 256> kTable = makeTable();

}  // namespace

uint32_t crc32cUpdate(uint32_t crc, std::span<const uint8_t> bytes) {
  uint32_t c = ~crc;  // the running register is kept un-inverted between calls
  for (const uint8_t b : bytes) c = kTable[(c ^ b) & 0xFFu] ^ (c >> 8);
  return ~c;
}

uint32_t crc32c(std::span<const uint8_t> bytes) {
  return crc32cUpdate(0u, bytes);
}

}  // namespace liwo
