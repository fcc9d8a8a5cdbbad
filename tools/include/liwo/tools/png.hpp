#pragma once
// A minimal RGB image and a PNG encoder that needs no compression library: the zlib stream uses only "stored"
// (uncompressed) deflate blocks, which every PNG reader accepts. Files are larger than compressed ones, which is
// fine for evaluation plots.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace liwo::png {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

// 8-bit RGB pixels, row-major from the top-left corner.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // 3 * width * height bytes

  Image() = default;
  Image(int w, int h, Rgb fill = {255, 255, 255});
  bool contains(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
  void set(int x, int y, Rgb c);  // ignored outside the image (callers may draw past the edges)
  Rgb at(int x, int y) const;     // requires contains(x, y)
};

// CRC-32 of ISO 3309 / PNG (polynomial 0xEDB88320 reflected); pass the previous value to continue a running CRC.
uint32_t crc32(const uint8_t* data, std::size_t n, uint32_t crc = 0);
// Adler-32 of RFC 1950.
uint32_t adler32(const uint8_t* data, std::size_t n);
// A zlib stream (RFC 1950) of `raw` in stored deflate blocks (RFC 1951, BTYPE=00) of at most 65535 bytes.
std::vector<uint8_t> zlibStored(const std::vector<uint8_t>& raw);

// The PNG file bytes: signature, IHDR (8-bit truecolour, no interlace), one IDAT, IEND. Throws
// std::invalid_argument for an empty or inconsistent image.
std::vector<uint8_t> encode(const Image& img);
// encode() to a file; throws std::runtime_error when it cannot be written.
void write(const std::filesystem::path& path, const Image& img);

}  // namespace liwo::png
