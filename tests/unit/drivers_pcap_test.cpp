// pcap reader and writer: round trip, both magics and byte orders, link types, VLAN, skipped frames, and
// truncated or garbage files (clear error with offset, never a crash), crash-safe flushing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"

namespace {

using namespace liwo::pcap;
using Bytes = std::vector<uint8_t>;

std::filesystem::path tempPath(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("liwo_pcap_" + std::to_string(::getpid()) + "_" + name);
}

Bytes readAll(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Hand-made pcap images, to test what our writer never produces.
struct Image {
  bool big_endian = false;
  bool ns = false;
  uint32_t link = 1;
  Bytes bytes;
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i)
      bytes.push_back(static_cast<uint8_t>(big_endian ? v >> (24 - 8 * i) : v >> (8 * i)));
  }
  void u16(uint16_t v) {
    for (int i = 0; i < 2; ++i)
      bytes.push_back(static_cast<uint8_t>(big_endian ? v >> (8 - 8 * i) : v >> (8 * i)));
  }
  Image(bool be, bool nanos, uint32_t link_type) : big_endian(be), ns(nanos), link(link_type) {
    u32(ns ? 0xA1B23C4D : 0xA1B2C3D4);
    u16(2);
    u16(4);
    u32(0);
    u32(0);
    u32(65535);
    u32(link);
  }
  void record(uint32_t sec, uint32_t frac, const Bytes& frame) {
    u32(sec);
    u32(frac);
    u32(static_cast<uint32_t>(frame.size()));
    u32(static_cast<uint32_t>(frame.size()));
    bytes.insert(bytes.end(), frame.begin(), frame.end());
  }
};

void be16(Bytes& b, uint16_t v) {
  b.push_back(static_cast<uint8_t>(v >> 8));
  b.push_back(static_cast<uint8_t>(v));
}

// IPv4 + UDP from 10.0.0.1:1111 to 10.0.0.2:2368 (protocol may be changed to make TCP, flags to fragment).
Bytes ipUdp(const Bytes& payload, uint8_t protocol = 17, uint16_t frag = 0x4000) {
  Bytes b = {0x45, 0};
  be16(b, static_cast<uint16_t>(28 + payload.size()));
  be16(b, 1);
  be16(b, frag);
  b.push_back(64);
  b.push_back(protocol);
  be16(b, 0);
  for (uint8_t v : {10, 0, 0, 1, 10, 0, 0, 2}) b.push_back(v);
  be16(b, 1111);
  be16(b, 2368);
  be16(b, static_cast<uint16_t>(8 + payload.size()));
  be16(b, 0);
  b.insert(b.end(), payload.begin(), payload.end());
  return b;
}

Bytes ethernet(const Bytes& ip, uint16_t ethertype = 0x0800, int vlans = 0) {
  Bytes b(12, 0xAB);
  for (int v = 0; v < vlans; ++v) {
    be16(b, v == 0 && vlans == 2 ? 0x88A8 : 0x8100);
    be16(b, 42);
  }
  be16(b, ethertype);
  b.insert(b.end(), ip.begin(), ip.end());
  return b;
}

void expectDatagram(PcapReader& r, int64_t t_ns, const Bytes& payload) {
  UdpDatagram d;
  ASSERT_EQ(r.next(d), ReadStatus::Datagram) << r.error();
  EXPECT_EQ(d.t_ns, t_ns);
  EXPECT_EQ(d.src_ip, 0x0A000001u);
  EXPECT_EQ(d.dst_ip, 0x0A000002u);
  EXPECT_EQ(d.src_port, 1111);
  EXPECT_EQ(d.dst_port, 2368);
  EXPECT_EQ(Bytes(d.payload.begin(), d.payload.end()), payload);
}

TEST(Pcap, WriterReaderRoundTripWithValidIpChecksum) {
  const auto path = tempPath("roundtrip.pcap");
  std::vector<Bytes> payloads;
  std::mt19937 rng(5);
  {
    PcapWriter w;
    ASSERT_TRUE(w.open(path.string())) << w.error();
    for (int i = 0; i < 50; ++i) {
      Bytes p(static_cast<size_t>(i * 37 % 1300));
      for (auto& b : p) b = static_cast<uint8_t>(rng());
      payloads.push_back(p);
      ASSERT_TRUE(w.write(1'700'000'000'123'456'789 + i * 1'000'000, {0xC0A801C9, 2368}, {0xFFFFFFFF, 2368}, p));
    }
    EXPECT_EQ(w.datagrams(), 50u);
  }
  const Bytes file = readAll(path);
  PcapReader r;
  ASSERT_TRUE(r.open(path.string())) << r.error();
  EXPECT_TRUE(r.nanosecond());
  EXPECT_EQ(r.linkType(), 1u);
  UdpDatagram d;
  size_t offset = 24;
  for (int i = 0; i < 50; ++i) {
    ASSERT_EQ(r.next(d), ReadStatus::Datagram) << r.error();
    EXPECT_EQ(d.t_ns, 1'700'000'000'123'456'789 + i * 1'000'000);
    EXPECT_EQ(d.src_ip, 0xC0A801C9u);
    EXPECT_EQ(formatIpv4(d.src_ip), "192.168.1.201");
    EXPECT_EQ(d.dst_port, 2368);
    EXPECT_EQ(Bytes(d.payload.begin(), d.payload.end()), payloads[i]);
    // IPv4 header of the frame on disk: its checksum verifies to zero.
    const std::span<const uint8_t> ip(file.data() + offset + 16 + 14, 20);
    EXPECT_EQ(internetChecksum(ip), 0) << "record " << i;
    offset += 16 + 14 + 20 + 8 + payloads[i].size();
  }
  EXPECT_EQ(r.next(d), ReadStatus::End);
  EXPECT_EQ(offset, file.size());
  std::filesystem::remove(path);
}

TEST(Pcap, InternetChecksumKnownValue) {
  // Example header from RFC 1071 discussions: 4500 0073 0000 4000 4011 [b861] c0a8 0001 c0a8 00c7.
  const Bytes h = {0x45, 0x00, 0x00, 0x73, 0x00, 0x00, 0x40, 0x00, 0x40, 0x11,
                   0x00, 0x00, 0xc0, 0xa8, 0x00, 0x01, 0xc0, 0xa8, 0x00, 0xc7};
  EXPECT_EQ(internetChecksum(h), 0xB861);
}

TEST(Pcap, BothMagicsAndByteOrders) {
  const Bytes payload = {1, 2, 3, 4, 5};
  for (bool be : {false, true})
    for (bool ns : {false, true}) {
      Image img(be, ns, 1);
      img.record(10, ns ? 999'999'999 : 999'999, ethernet(ipUdp(payload)));
      PcapReader r;
      ASSERT_TRUE(r.openMemory(img.bytes)) << r.error();
      EXPECT_EQ(r.nanosecond(), ns);
      expectDatagram(r, 10'000'000'000 + 999'999'999 - (ns ? 0 : 999), payload);
      UdpDatagram d;
      EXPECT_EQ(r.next(d), ReadStatus::End);
    }
}

TEST(Pcap, LinkTypesAndVlanTags) {
  const Bytes payload = {9, 8, 7};
  {
    Image img(false, false, 1);
    img.record(1, 0, ethernet(ipUdp(payload), 0x0800, 1));
    img.record(1, 1, ethernet(ipUdp(payload), 0x0800, 2));  // QinQ
    PcapReader r;
    ASSERT_TRUE(r.openMemory(img.bytes));
    expectDatagram(r, 1'000'000'000, payload);
    expectDatagram(r, 1'000'001'000, payload);
  }
  {
    Image img(false, false, 113);  // Linux cooked: 16-byte header, protocol at 14
    Bytes f(14, 0);
    be16(f, 0x0800);
    const Bytes ip = ipUdp(payload);
    f.insert(f.end(), ip.begin(), ip.end());
    img.record(2, 0, f);
    PcapReader r;
    ASSERT_TRUE(r.openMemory(img.bytes));
    expectDatagram(r, 2'000'000'000, payload);
  }
  {
    Image img(false, false, 276);  // SLL2: protocol first, 20-byte header
    Bytes f;
    be16(f, 0x0800);
    f.resize(20, 0);
    const Bytes ip = ipUdp(payload);
    f.insert(f.end(), ip.begin(), ip.end());
    img.record(3, 0, f);
    PcapReader r;
    ASSERT_TRUE(r.openMemory(img.bytes));
    expectDatagram(r, 3'000'000'000, payload);
  }
  {
    Image img(false, false, 101);  // raw IPv4
    img.record(4, 0, ipUdp(payload));
    PcapReader r;
    ASSERT_TRUE(r.openMemory(img.bytes));
    expectDatagram(r, 4'000'000'000, payload);
  }
  {
    Image img(false, false, 105);  // 802.11: not supported
    PcapReader r;
    EXPECT_FALSE(r.openMemory(img.bytes));
    EXPECT_NE(r.error().find("link type 105"), std::string::npos) << r.error();
  }
}

TEST(Pcap, SkipsNonUdpAndFragments) {
  const Bytes payload = {42};
  Image img(false, false, 1);
  img.record(1, 0, ethernet(Bytes(28, 0), 0x0806));        // ARP
  img.record(1, 1, ethernet(ipUdp(payload, 6)));           // TCP
  img.record(1, 2, ethernet(Bytes(40, 0x60), 0x86DD));     // IPv6
  img.record(1, 3, ethernet(ipUdp(payload, 17, 0x2000)));  // first fragment (MF)
  img.record(1, 4, ethernet(ipUdp(payload, 17, 0x0010)));  // later fragment
  img.record(1, 5, Bytes(6, 0));                           // runt frame
  img.record(1, 6, ethernet(ipUdp(payload)));
  PcapReader r;
  ASSERT_TRUE(r.openMemory(img.bytes));
  expectDatagram(r, 1'000'006'000, payload);
  UdpDatagram d;
  EXPECT_EQ(r.next(d), ReadStatus::End);
  EXPECT_EQ(r.stats().records, 7u);
  EXPECT_EQ(r.stats().skipped_non_udp, 3u);
  EXPECT_EQ(r.stats().skipped_fragments, 2u);
  EXPECT_EQ(r.stats().skipped_malformed, 1u);
}

TEST(Pcap, SnapTruncatedFrameClipsPayload) {
  Image img(false, false, 1);
  Bytes f = ethernet(ipUdp(Bytes(100, 7)));
  f.resize(f.size() - 60);  // captured with a small snaplen
  img.record(1, 0, f);
  PcapReader r;
  ASSERT_TRUE(r.openMemory(img.bytes));
  UdpDatagram d;
  ASSERT_EQ(r.next(d), ReadStatus::Datagram);
  EXPECT_EQ(d.payload.size(), 40u);
}

TEST(Pcap, EveryTruncationGivesErrorWithOffsetNeverCrash) {
  Image img(false, true, 1);
  img.record(1, 0, ethernet(ipUdp(Bytes(30, 1))));
  img.record(2, 0, ethernet(ipUdp(Bytes(30, 2))));
  const size_t second = 24 + 16 + 14 + 28 + 30;
  for (size_t n = 0; n < img.bytes.size(); ++n) {
    const Bytes cut(img.bytes.begin(), img.bytes.begin() + static_cast<std::ptrdiff_t>(n));
    PcapReader r;
    if (!r.openMemory(cut)) {
      EXPECT_LT(n, 24u);
      EXPECT_NE(r.error().find("byte offset"), std::string::npos);
      continue;
    }
    UdpDatagram d;
    int got = 0;
    ReadStatus st;
    while ((st = r.next(d)) == ReadStatus::Datagram) ++got;
    if (n == 24 || n == second) {
      EXPECT_EQ(st, ReadStatus::End) << n;  // cut exactly between records: a clean, shorter file
    } else {
      ASSERT_EQ(st, ReadStatus::Error) << n;
      const size_t record = n < second ? 24 : second;
      EXPECT_NE(r.error().find("offset " + std::to_string(record)), std::string::npos) << n << ": " << r.error();
      EXPECT_EQ(r.next(d), ReadStatus::Error);  // stays failed
    }
    EXPECT_EQ(got, n < second ? 0 : 1) << n;
  }
}

TEST(Pcap, GarbageAndBadHeaders) {
  PcapReader r;
  EXPECT_FALSE(r.open("/nonexistent/dir/file.pcap"));
  EXPECT_NE(r.error().find("cannot open"), std::string::npos);
  const Bytes ng = {0x0A, 0x0D, 0x0D, 0x0A, 0, 0, 0, 0};  // pcapng
  EXPECT_FALSE(r.openMemory(ng));
  EXPECT_NE(r.error().find("pcapng"), std::string::npos);
  Image v(false, false, 1);
  v.bytes[4] = 3;  // major version 3
  EXPECT_FALSE(r.openMemory(v.bytes));
  Image huge(false, false, 1);
  huge.u32(1);
  huge.u32(0);
  huge.u32(0x7FFFFFFF);  // record length
  huge.u32(0x7FFFFFFF);
  ASSERT_TRUE(r.openMemory(huge.bytes));
  UdpDatagram d;
  EXPECT_EQ(r.next(d), ReadStatus::Error);
  EXPECT_NE(r.error().find("implausible record length"), std::string::npos);
  EXPECT_NE(r.error().find("offset 24"), std::string::npos);
  Image frac(false, false, 1);
  frac.record(1, 1'000'000, ethernet(ipUdp({1})));  // microsecond fraction out of range
  ASSERT_TRUE(r.openMemory(frac.bytes));
  EXPECT_EQ(r.next(d), ReadStatus::Error);
  // Random bytes after a valid header: error or skipped records, never a crash.
  std::mt19937 rng(9);
  for (int i = 0; i < 200; ++i) {
    Image g(i % 2 == 0, i % 3 == 0, 1);
    for (int k = 0; k < 300; ++k) g.bytes.push_back(static_cast<uint8_t>(rng()));
    PcapReader gr;
    ASSERT_TRUE(gr.openMemory(g.bytes));
    int n = 0;
    while (gr.next(d) == ReadStatus::Datagram && n < 1000) ++n;
  }
}

TEST(Pcap, FlushedDataSurvivesACrash) {
  const auto path = tempPath("crash.pcap");
  PcapWriter w;
  ASSERT_TRUE(w.open(path.string(), 1 << 20));  // large buffer: only explicit flushes write
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(w.write(i, {1, 1}, {2, 2}, Bytes(100, static_cast<uint8_t>(i))));
  ASSERT_TRUE(w.flush());
  for (int i = 10; i < 15; ++i) ASSERT_TRUE(w.write(i, {1, 1}, {2, 2}, Bytes(100, 0)));
  // The writer is still open with 5 buffered datagrams (as if the process died now): the file on disk is
  // valid and holds exactly the flushed ones.
  PcapReader r;
  ASSERT_TRUE(r.open(path.string())) << r.error();
  UdpDatagram d;
  int n = 0;
  while (r.next(d) == ReadStatus::Datagram) {
    EXPECT_EQ(d.payload[0], n);
    ++n;
  }
  EXPECT_EQ(n, 10);
  EXPECT_TRUE(r.error().empty()) << r.error();
  w.close();
  ASSERT_TRUE(r.open(path.string()));
  n = 0;
  while (r.next(d) == ReadStatus::Datagram) ++n;
  EXPECT_EQ(n, 15);
  std::filesystem::remove(path);
}

TEST(Pcap, Ipv4Text) {
  uint32_t ip = 0;
  EXPECT_TRUE(parseIpv4("192.168.1.201", ip));
  EXPECT_EQ(ip, 0xC0A801C9u);
  EXPECT_TRUE(parseIpv4("0.0.0.0", ip));
  EXPECT_EQ(ip, 0u);
  for (const char* bad : {"", "1.2.3", "1.2.3.4.5", "256.1.1.1", "1..2.3", "a.b.c.d", "1.2.3.4 ", "1234.1.1.1"})
    EXPECT_FALSE(parseIpv4(bad, ip)) << bad;
}

}  // namespace
