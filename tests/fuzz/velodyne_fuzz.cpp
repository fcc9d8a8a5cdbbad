// Fuzz target: Velodyne data and position packets, NMEA sentences, and the sweep assembler behind the decoder.
// Inputs are tried raw and "repaired" (valid size, factory bytes and block flags) to reach the decoding paths.
#include <cstdint>
#include <cstring>
#include <string_view>
#include <vector>

#include "liwo/drivers/nmea.hpp"
#include "liwo/drivers/sweep_assembler.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/velodyne_position.hpp"

using namespace liwo::velodyne;

namespace {

void decodeAll(Model m, std::span<const uint8_t> packet, int64_t host_t_ns) {
  for (ReturnSelect sel : {ReturnSelect::All, ReturnSelect::Last}) {
    DecoderConfig cfg;
    cfg.model = m;
    cfg.returns = sel;
    PacketDecoder dec(cfg);
    std::vector<liwo::Point> pts;
    std::vector<PointInfo> infos;
    pts.reserve(384);
    infos.reserve(384);
    const auto s = dec.decode(packet, host_t_ns, pts, &infos);
    if (s && pts.size() > 384) __builtin_trap();  // a packet holds at most 12 x 32 returns
    if (pts.size() != infos.size()) __builtin_trap();
    SweepAssembler a(m, {.slices_per_rotation = 3, .pool_size = 2, .reserve_points = 16});
    for (int i = 0; i < 3; ++i) a.addPacket(dec, packet, host_t_ns + i * 1'000'000);
    a.flush();
    while (auto h = a.pop()) a.release(h);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> in(data, size);
  int64_t host = 0;
  if (size >= 8) std::memcpy(&host, data, 8);
  // Host clocks (CLOCK_REALTIME ns, ~1.7e18 today) are far from the int64 limits; the decoder's time arithmetic
  // is meant for |t| < 4e18 (until about 2096), so keep the fuzzed time in [0, 4e18).
  host = static_cast<int64_t>(static_cast<uint64_t>(host) % 4'000'000'000'000'000'000ULL);
  for (Model m : {Model::VLP16, Model::VLP32C, Model::HDL32E}) decodeAll(m, in, host);
  (void)parsePositionPacket(in);
  (void)liwo::nmea::parseRmc(std::string_view(reinterpret_cast<const char*>(data), size));

  std::vector<uint8_t> packet(kPacketBytes, 0);
  if (size > 0) std::memcpy(packet.data(), data, size < packet.size() ? size : packet.size());
  const uint8_t selector = size > 0 ? data[0] : 0;
  packet[1204] = static_cast<uint8_t>(0x37 + selector % 3);
  const Model m = static_cast<Model>((selector / 3) % 3);
  packet[1205] = productId(m);
  if (selector & 0x80)
    for (int b = 0; b < kBlocksPerPacket; ++b) {
      packet[b * 100] = 0xFF;
      packet[b * 100 + 1] = 0xEE;
      packet[b * 100 + 3] %= 141;  // azimuth < 36096: mostly valid
    }
  decodeAll(m, packet, host);
  std::vector<uint8_t> position(kPositionPacketBytes, 0);
  if (size > 0) std::memcpy(position.data(), data, size < position.size() ? size : position.size());
  (void)parsePositionPacket(position);
  return 0;
}
