// The stored-block PNG encoder: checksums against published check values, and the file structure decoded back
// (chunk CRCs, zlib header, stored blocks, Adler-32, pixels).
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "liwo/tools/png.hpp"

namespace liwo::png {
namespace {

uint32_t be32(const std::vector<uint8_t>& b, std::size_t at) {
  return uint32_t(b.at(at)) << 24 | uint32_t(b.at(at + 1)) << 16 | uint32_t(b.at(at + 2)) << 8 | b.at(at + 3);
}

struct Chunk {
  std::string type;
  std::vector<uint8_t> data;
};

// Splits a PNG into chunks, checking the signature and every chunk's CRC.
std::vector<Chunk> chunks(const std::vector<uint8_t>& file) {
  const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  EXPECT_EQ(std::memcmp(file.data(), sig, 8), 0);
  std::vector<Chunk> out;
  std::size_t at = 8;
  while (at + 12 <= file.size()) {
    const uint32_t len = be32(file, at);
    Chunk c;
    c.type.assign(file.begin() + at + 4, file.begin() + at + 8);
    c.data.assign(file.begin() + at + 8, file.begin() + at + 8 + len);
    EXPECT_EQ(be32(file, at + 8 + len), crc32(file.data() + at + 4, 4 + len)) << c.type;
    out.push_back(std::move(c));
    at += 12 + len;
  }
  EXPECT_EQ(at, file.size());
  return out;
}

// Inflates a zlib stream made only of stored blocks, checking its framing and Adler-32.
std::vector<uint8_t> inflateStored(const std::vector<uint8_t>& z, int* blocks) {
  EXPECT_EQ(z.at(0), 0x78);
  EXPECT_EQ(((z.at(0) << 8) | z.at(1)) % 31, 0);
  std::vector<uint8_t> raw;
  std::size_t at = 2;
  *blocks = 0;
  bool final = false;
  while (!final) {
    const uint8_t hdr = z.at(at);
    final = hdr & 1;
    EXPECT_EQ((hdr >> 1) & 3, 0) << "not a stored block";
    const uint16_t len = uint16_t(z.at(at + 1) | z.at(at + 2) << 8);
    const uint16_t nlen = uint16_t(z.at(at + 3) | z.at(at + 4) << 8);
    EXPECT_EQ(uint16_t(~len), nlen);
    raw.insert(raw.end(), z.begin() + at + 5, z.begin() + at + 5 + len);
    at += 5 + len;
    ++*blocks;
  }
  EXPECT_EQ(be32(z, at), adler32(raw.data(), raw.size()));
  EXPECT_EQ(at + 4, z.size());
  return raw;
}

TEST(Checksums, PublishedCheckValues) {
  const std::string s = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const uint8_t*>(s.data()), s.size()), 0xCBF43926u);  // CRC-32 "check"
  const std::string w = "Wikipedia";
  EXPECT_EQ(adler32(reinterpret_cast<const uint8_t*>(w.data()), w.size()), 0x11E60398u);
  EXPECT_EQ(adler32(nullptr, 0), 1u);
  const uint8_t iend[4] = {'I', 'E', 'N', 'D'};
  EXPECT_EQ(crc32(iend, 4), 0xAE426082u);  // the CRC every PNG file ends with
  // A running CRC equals the CRC of the concatenation.
  const auto* p = reinterpret_cast<const uint8_t*>(s.data());
  EXPECT_EQ(crc32(p + 4, 5, crc32(p, 4)), 0xCBF43926u);
}

TEST(Zlib, EmptyAndMultiBlockStreams) {
  int blocks = 0;
  EXPECT_TRUE(inflateStored(zlibStored({}), &blocks).empty());
  EXPECT_EQ(blocks, 1);
  std::vector<uint8_t> big(200000);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = uint8_t(i * 7 + i / 300);
  EXPECT_EQ(inflateStored(zlibStored(big), &blocks), big);
  EXPECT_EQ(blocks, 4);  // 3 x 65535 + 3395
  std::vector<uint8_t> exact(65535, 9);
  EXPECT_EQ(inflateStored(zlibStored(exact), &blocks), exact);
  EXPECT_EQ(blocks, 1);
}

TEST(Png, StructureAndPixelsRoundTrip) {
  Image img(300, 100, {10, 20, 30});  // 300*3+1 = 901 bytes per row, 90100 bytes: two stored blocks
  img.set(0, 0, {255, 0, 0});
  img.set(299, 99, {0, 255, 0});
  img.set(-1, 5, {1, 1, 1});  // outside: ignored
  img.set(300, 5, {1, 1, 1});
  const std::vector<uint8_t> file = encode(img);
  const auto cs = chunks(file);
  ASSERT_EQ(cs.size(), 3u);
  EXPECT_EQ(cs[0].type, "IHDR");
  EXPECT_EQ(cs[1].type, "IDAT");
  EXPECT_EQ(cs[2].type, "IEND");
  ASSERT_EQ(cs[0].data.size(), 13u);
  EXPECT_EQ(be32(cs[0].data, 0), 300u);
  EXPECT_EQ(be32(cs[0].data, 4), 100u);
  EXPECT_EQ(cs[0].data[8], 8);   // bit depth
  EXPECT_EQ(cs[0].data[9], 2);   // truecolour
  EXPECT_EQ(cs[0].data[12], 0);  // no interlace
  int blocks = 0;
  const std::vector<uint8_t> raw = inflateStored(cs[1].data, &blocks);
  EXPECT_EQ(blocks, 2);
  ASSERT_EQ(raw.size(), 100u * 901u);
  for (int y = 0; y < 100; ++y) {
    ASSERT_EQ(raw[y * 901], 0) << "filter byte of row " << y;
    for (int x = 0; x < 300; ++x) {
      const Rgb c = img.at(x, y);
      ASSERT_EQ(raw[y * 901 + 1 + x * 3], c.r);
      ASSERT_EQ(raw[y * 901 + 2 + x * 3], c.g);
      ASSERT_EQ(raw[y * 901 + 3 + x * 3], c.b);
    }
  }
  EXPECT_EQ(raw[1], 255);
  EXPECT_EQ(img.at(1, 5), (Rgb{10, 20, 30}));
  EXPECT_EQ(raw[99 * 901 + 1 + 299 * 3 + 1], 255);
}

TEST(Png, WritesAFileAndRejectsBadImages) {
  const auto path = std::filesystem::temp_directory_path() / "liwo_tools_png_test.png";
  Image img(4, 3, {1, 2, 3});
  write(path, img);
  std::ifstream in(path, std::ios::binary);
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(bytes, encode(img));
  EXPECT_THROW(Image(0, 5), std::invalid_argument);
  Image broken(2, 2);
  broken.rgb.pop_back();
  EXPECT_THROW(encode(broken), std::invalid_argument);
  EXPECT_THROW(write("/nonexistent_dir_liwo/x.png", img), std::runtime_error);
}

}  // namespace
}  // namespace liwo::png
