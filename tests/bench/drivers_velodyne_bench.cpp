// Velodyne decoding and sweep assembly throughput. Targets: one VLP-16 packet < 5 us; one whole HDL-32E
// rotation (decode + assemble, 600 rpm) < 2 ms.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "liwo/drivers/sweep_assembler.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"

namespace {

using namespace liwo::velodyne;
using Packet = std::array<uint8_t, 1206>;

// Packets of a sensor at 600 rpm seeing a room (ranges vary, ~10 % no return).
std::vector<Packet> makePackets(Model m, ReturnMode mode, int count) {
  PacketEncoder enc(m, mode);
  std::vector<Packet> out;
  Packet p{};
  const double deg_per_firing = 3600.0 * sequencePeriodNs(m) * 1e-9;
  for (int64_t f = 0; static_cast<int>(out.size()) < count; ++f) {
    FiringSequence s;
    s.azimuth_deg = std::fmod(deg_per_firing * static_cast<double>(f), 360.0);
    for (int l = 0; l < 32; ++l) {
      s.range_m[l] = (f + l) % 10 == 0 ? 0.f : 2.f + 20.f * std::fabs(std::sin(0.01 * static_cast<double>(f) + l));
      s.intensity[l] = static_cast<uint8_t>(f + l);
    }
    const uint32_t ts = static_cast<uint32_t>(f * sequencePeriodNs(m) / 1000);
    if (enc.add(s, ts, p)) out.push_back(p);
    if (mode == ReturnMode::Dual) {
      s.range_m[3] += 1.f;
      if (enc.add(s, ts, p)) out.push_back(p);
    }
  }
  return out;
}

void decodePacket(benchmark::State& state, Model m, ReturnMode mode) {
  const auto packets = makePackets(m, mode, 64);
  PacketDecoder dec({.model = m});
  std::vector<liwo::Point> pts;
  std::vector<PointInfo> infos;
  pts.reserve(384);
  infos.reserve(384);
  size_t i = 0;
  for (auto _ : state) {
    pts.clear();
    infos.clear();
    auto s = dec.decode(packets[i++ % packets.size()], 0, pts, &infos);
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(pts.data());
  }
  state.counters["points/packet"] =
      static_cast<double>(dec.stats().points) / static_cast<double>(state.iterations());
}

void BM_DecodeVlp16Packet(benchmark::State& s) {
  decodePacket(s, Model::VLP16, ReturnMode::Strongest);
}
void BM_DecodeVlp16DualPacket(benchmark::State& s) {
  decodePacket(s, Model::VLP16, ReturnMode::Dual);
}
void BM_DecodeVlp32cPacket(benchmark::State& s) {
  decodePacket(s, Model::VLP32C, ReturnMode::Strongest);
}
void BM_DecodeHdl32ePacket(benchmark::State& s) {
  decodePacket(s, Model::HDL32E, ReturnMode::Strongest);
}
BENCHMARK(BM_DecodeVlp16Packet);
BENCHMARK(BM_DecodeVlp16DualPacket);
BENCHMARK(BM_DecodeVlp32cPacket);
BENCHMARK(BM_DecodeHdl32ePacket);

// One iteration = every packet of one HDL-32E rotation decoded and assembled, the sweep handed out and released.
void BM_AssembleHdl32eRotation(benchmark::State& state) {
  const int per_rotation = static_cast<int>(std::lround(1e8 / (12 * 46080.0)));  // 600 rpm: 181 packets
  const auto packets = makePackets(Model::HDL32E, ReturnMode::Strongest, per_rotation * 8);
  PacketDecoder dec({.model = Model::HDL32E});
  SweepAssembler a(Model::HDL32E);
  size_t i = 0, sweeps = 0, points = 0;
  for (auto _ : state) {
    for (int k = 0; k < per_rotation; ++k) {
      a.addPacket(dec, packets[i], 0);
      i = (i + 1) % packets.size();
      if (i == 0) a.flush();  // the synthetic clock restarts
      while (auto h = a.pop()) {
        ++sweeps;
        points += h.sweep->points.size();
        a.release(h);
      }
    }
  }
  state.counters["points/sweep"] = sweeps ? static_cast<double>(points) / static_cast<double>(sweeps) : 0.0;
}
BENCHMARK(BM_AssembleHdl32eRotation)->Unit(benchmark::kMicrosecond);

}  // namespace
