// The fuzz seed corpora (tests/fuzz/corpus/velodyne, .../pcap) are generated here from the encoder and writer;
// this test checks the kept files are exactly what the generator makes and that every seed is valid input.
// Regenerate with LIWO_WRITE_CORPUS=1 ./drivers_velodyne_corpus_test
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"
#include "liwo/drivers/velodyne_position.hpp"
#include "test_data.hpp"

namespace {

using namespace liwo::velodyne;
using Bytes = std::vector<uint8_t>;
constexpr const char* kNmea = "$GPRMC,081721.00,A,4950.1438294,N,02400.7076132,E,0.226,281.5,200521,0.0,E,A*3D";

Bytes dataPacket(Model m, ReturnMode mode, double az0) {
  PacketEncoder enc(m, mode);
  std::array<uint8_t, 1206> p{};
  for (int call = 0;; ++call) {
    FiringSequence s;
    const int firing = mode == ReturnMode::Dual ? call / 2 : call;
    s.azimuth_deg = az0 + 0.2 * firing;
    for (int l = 0; l < 32; ++l) {
      s.range_m[l] =
          (l + firing) % 5 == 0 ? 0.f : 1.f + 0.37f * l + 0.01f * firing + (call % 2) * 0.5f * (l % 3 == 0);
      s.intensity[l] = static_cast<uint8_t>(l * 7 + firing);
    }
    if (enc.add(s, 1'041'277'229, p)) break;
  }
  return Bytes(p.begin(), p.end());
}

std::map<std::string, Bytes> velodyneSeeds() {
  std::map<std::string, Bytes> seeds;
  seeds["vlp16_strongest"] = dataPacket(Model::VLP16, ReturnMode::Strongest, 359.0);
  seeds["vlp16_dual"] = dataPacket(Model::VLP16, ReturnMode::Dual, 10.0);
  seeds["vlp32c_strongest"] = dataPacket(Model::VLP32C, ReturnMode::Strongest, 89.5);
  seeds["hdl32e_last"] = dataPacket(Model::HDL32E, ReturnMode::Last, 180.0);
  const auto pos = encodePositionPacket(1'041'277'229, std::string(kNmea) + "\r\n");
  seeds["position_gprmc"] = Bytes(pos.begin(), pos.end());
  seeds["nmea_sentence"] = Bytes(kNmea, kNmea + std::char_traits<char>::length(kNmea));
  return seeds;
}

Bytes readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::map<std::string, Bytes> pcapSeeds() {
  std::map<std::string, Bytes> seeds;
  const auto tmp =
      std::filesystem::temp_directory_path() / ("liwo_corpus_" + std::to_string(::getpid()) + ".pcap");
  {
    liwo::pcap::PcapWriter w;
    EXPECT_TRUE(w.open(tmp.string()));
    const Bytes data = dataPacket(Model::VLP16, ReturnMode::Strongest, 0.0);
    const auto pos = encodePositionPacket(1'041'277'229, kNmea);
    w.write(1'621'498'641'277'229'000, {0xC0A801C9, 2368}, {0xFFFFFFFF, 2368}, data);
    w.write(1'621'498'641'278'000'000, {0xC0A801C9, 8308}, {0xFFFFFFFF, 8308}, pos);
  }
  seeds["writer_data_and_position"] = readFile(tmp);
  std::filesystem::remove(tmp);
  // Big-endian microsecond file, Ethernet with a VLAN tag, one tiny UDP datagram; then the same cut short.
  Bytes be = {0xA1, 0xB2, 0xC3, 0xD4, 0, 2, 0, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF, 0, 0, 0, 1};
  const Bytes frame = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 2,    0,    0, 0,  0,  1, 0x81, 0x00, 0x00, 0x2A, 0x08,
                       0x00, 0x45, 0,    0,    31,   0,    1,    0x40, 0, 64, 17, 0, 0,    10,   0,    0,    1,
                       10,   0,    0,    2,    0x04, 0x57, 0x09, 0x40, 0, 11, 0,  0, 'a',  'b',  'c'};
  const Bytes rec = {0, 0, 0, 1,
                     0, 0, 0, 5,
                     0, 0, 0, static_cast<uint8_t>(frame.size()),
                     0, 0, 0, static_cast<uint8_t>(frame.size())};
  be.insert(be.end(), rec.begin(), rec.end());
  be.insert(be.end(), frame.begin(), frame.end());
  seeds["bigendian_us_vlan"] = be;
  seeds["truncated_record"] = Bytes(be.begin(), be.end() - 10);
  return seeds;
}

void checkOrWrite(const std::string& corpus, const std::map<std::string, Bytes>& seeds) {
  const auto dir = liwo::test::sourceDir() / "tests/fuzz/corpus" / corpus;
  const char* write = std::getenv("LIWO_WRITE_CORPUS");
  size_t total = 0;
  for (const auto& [name, bytes] : seeds) {
    total += bytes.size();
    if (write != nullptr && std::string(write) == "1") {
      std::filesystem::create_directories(dir);
      std::ofstream(dir / name, std::ios::binary)
          .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    }
    EXPECT_EQ(readFile(dir / name), bytes) << "corpus file " << (dir / name) << " is stale";
  }
  EXPECT_LT(total, 50u * 1024);
}

TEST(FuzzCorpus, VelodyneSeedsAreValidPackets) {
  const auto seeds = velodyneSeeds();
  checkOrWrite("velodyne", seeds);
  for (const char* name : {"vlp16_strongest", "vlp16_dual", "vlp32c_strongest", "hdl32e_last"}) {
    const Bytes& p = seeds.at(name);
    const auto model = modelFromProductId(p[1205]);
    ASSERT_TRUE(model);
    PacketDecoder dec({.model = *model});
    std::vector<liwo::Point> pts;
    EXPECT_TRUE(dec.decode(p, 0, pts)) << name;
    EXPECT_GT(pts.size(), 100u) << name;
  }
  const auto pos = parsePositionPacket(seeds.at("position_gprmc"));
  ASSERT_TRUE(pos);
  EXPECT_TRUE(pos->rmc.has_value());
}

TEST(FuzzCorpus, PcapSeedsAreReadable) {
  const auto seeds = pcapSeeds();
  checkOrWrite("pcap", seeds);
  liwo::pcap::UdpDatagram d;
  {
    liwo::pcap::PcapReader r;
    ASSERT_TRUE(r.openMemory(seeds.at("writer_data_and_position")));
    ASSERT_EQ(r.next(d), liwo::pcap::ReadStatus::Datagram);
    EXPECT_EQ(d.payload.size(), 1206u);
    ASSERT_EQ(r.next(d), liwo::pcap::ReadStatus::Datagram);
    EXPECT_EQ(d.payload.size(), 512u);
    EXPECT_EQ(r.next(d), liwo::pcap::ReadStatus::End);
  }
  {
    liwo::pcap::PcapReader r;
    ASSERT_TRUE(r.openMemory(seeds.at("bigendian_us_vlan"))) << r.error();
    ASSERT_EQ(r.next(d), liwo::pcap::ReadStatus::Datagram) << r.error();
    EXPECT_EQ(d.t_ns, 1'000'005'000);
    EXPECT_EQ(d.dst_port, 2368);
    EXPECT_EQ(std::string(d.payload.begin(), d.payload.end()), "abc");
  }
  {
    liwo::pcap::PcapReader r;
    ASSERT_TRUE(r.openMemory(seeds.at("truncated_record")));
    EXPECT_EQ(r.next(d), liwo::pcap::ReadStatus::Error);
    EXPECT_NE(r.error().find("offset 24"), std::string::npos) << r.error();
  }
}

}  // namespace
