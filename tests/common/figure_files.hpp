#pragma once
// Checks of the figures liwo-plot writes: a PNG's signature and IHDR size, an SVG's root element.
#include <cstdint>
#include <string>

namespace liwo::test {

struct PngSize {
  bool valid = false;  // the 8-byte signature and an IHDR chunk of 13 bytes first
  uint32_t width = 0, height = 0;
};

inline PngSize pngSize(const std::string& bytes) {
  PngSize s;
  if (bytes.size() < 33 || bytes.compare(0, 8, std::string("\x89PNG\r\n\x1a\n", 8)) != 0) return s;
  const auto be32 = [&](std::size_t at) {
    uint32_t v = 0;
    for (std::size_t k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(bytes[at + k]);
    return v;
  };
  s.valid = be32(8) == 13 && bytes.compare(12, 4, "IHDR") == 0;
  s.width = be32(16);
  s.height = be32(20);
  return s;
}

// An SVG document: the XML prolog at most, then an <svg> root that is closed at the end.
inline bool isSvg(const std::string& text) {
  const auto root = text.find("<svg");
  const auto end = text.rfind("</svg>");
  return root != std::string::npos && root < 300 && end != std::string::npos && end > root &&
         text.find_first_not_of(" \r\n", end + 6) == std::string::npos;
}

}  // namespace liwo::test
