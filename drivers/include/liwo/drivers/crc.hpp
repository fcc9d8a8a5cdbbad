#pragma once
// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78, init and final XOR 0xFFFFFFFF), the checksum of the
// project's wire formats. Chosen over CRC-32 (IEEE) for its better error detection on short messages.
// Check value: crc32c("123456789") == 0xE3069283.
#include <cstdint>
#include <span>

namespace liwo {

inline constexpr uint32_t kCrc32cCheck = 0xE3069283u;

// CRC-32C of bytes, in one call.
uint32_t crc32c(std::span<const uint8_t> bytes);

// Incremental form: crc = crc32cUpdate(crc, part) over parts, starting at 0; equals crc32c of the concatenation.
uint32_t crc32cUpdate(uint32_t crc, std::span<const uint8_t> bytes);

}  // namespace liwo
