// Real Velodyne captures decoded by our pcap reader, packet decoder and sweep assembler, checked against
// tier4/nebula's decoding of the same packets (their last rotation, saved as binary PCD) and against the NMEA
// sentences of a capture with position packets.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/sweep_assembler.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/velodyne_position.hpp"
#include "test_data.hpp"

namespace {

using namespace liwo::velodyne;

struct PcdCloud {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<uint8_t> channel;  // empty when the file has no channel field
};

// Tiny binary PCD reader: FIELDS/SIZE/TYPE/COUNT/POINTS header then packed little-endian records.
PcdCloud readPcd(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string text(bytes.begin(), bytes.end());
  const std::string marker = "DATA binary\n";
  const size_t data = text.find(marker);
  EXPECT_NE(data, std::string::npos) << "not a binary PCD";
  if (data == std::string::npos) return {};
  std::map<std::string, std::vector<std::string>> header;
  size_t pos = 0;
  while (pos < data) {
    const size_t eol = text.find('\n', pos);
    std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> words;
    size_t a = 0;
    while (a < line.size()) {
      const size_t b = line.find(' ', a);
      words.push_back(line.substr(a, b == std::string::npos ? std::string::npos : b - a));
      if (b == std::string::npos) break;
      a = b + 1;
    }
    header[words[0]] = std::vector<std::string>(words.begin() + 1, words.end());
  }
  const auto& fields = header["FIELDS"];
  size_t stride = 0;
  std::map<std::string, size_t> offset;
  for (size_t i = 0; i < fields.size(); ++i) {
    offset[fields[i]] = stride;
    stride += std::stoul(header["SIZE"][i]) * std::stoul(header["COUNT"][i]);
  }
  const size_t n = std::stoul(header["POINTS"][0]);
  const size_t start = data + marker.size();
  EXPECT_EQ(bytes.size(), start + n * stride) << "PCD size mismatch";
  PcdCloud cloud;
  const bool has_channel = offset.count("channel") > 0;
  for (size_t i = 0; i < n && start + (i + 1) * stride <= bytes.size(); ++i) {
    const char* rec = bytes.data() + start + i * stride;
    float v[3];
    std::memcpy(&v[0], rec + offset["x"], 4);
    std::memcpy(&v[1], rec + offset["y"], 4);
    std::memcpy(&v[2], rec + offset["z"], 4);
    cloud.xyz.emplace_back(v[0], v[1], v[2]);
    if (has_channel) {
      uint16_t c = 0;
      std::memcpy(&c, rec + offset["channel"], 2);
      cloud.channel.push_back(static_cast<uint8_t>(c));
    }
  }
  return cloud;
}

// Nearest-neighbour lookup on a hash grid (cell 5 cm; searches the 27 neighbouring cells).
class Grid {
 public:
  explicit Grid(const std::vector<Eigen::Vector3f>& pts) : pts_(pts) {
    for (size_t i = 0; i < pts.size(); ++i) cells_[key(cell(pts[i]))].push_back(i);
  }
  float nearest(const Eigen::Vector3f& p) const {
    float best = 1e9f;
    const Eigen::Vector3i c = cell(p);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (size_t i : it->second) best = std::min(best, (pts_[i] - p).norm());
        }
    return best;
  }

 private:
  static Eigen::Vector3i cell(const Eigen::Vector3f& p) { return (p / 0.05f).array().floor().cast<int>(); }
  static int64_t key(const Eigen::Vector3i& c) {
    return (static_cast<int64_t>(c.x() + 100000) * 200000 + (c.y() + 100000)) * 200000 + (c.z() + 100000);
  }
  const std::vector<Eigen::Vector3f>& pts_;
  std::unordered_map<int64_t, std::vector<size_t>> cells_;
};

struct Decoded {
  std::vector<liwo::Sweep> sweeps;
  std::vector<bool> partial;
  DecoderStats decoder;
  SweepStats assembler;
  size_t data_packets = 0;
};

// nebula's decoder (the version that wrote the PCDs) simplifies the per-point azimuth in two ways; to compare
// point for point we move our points to where nebula's convention puts them (the test's only use of this):
//  - VLP-16 dual: the last block pair of a packet gets no interpolation (azimuth held at the block's value);
//  - VLP-32C: laser l is interpolated as if fired at l x 2.304 us, where the manual fires pairs, (l/2) x 2.304 us.
void toNebulaAzimuth(Model model, std::span<const uint8_t> payload, const PacketSummary& packet,
                     std::span<liwo::Point> points, std::span<const PointInfo> infos) {
  const bool dual = packet.mode == ReturnMode::Dual;
  const int blocks_per_group = dual ? 2 : 1;
  const int groups = kBlocksPerPacket / blocks_per_group;
  auto block_az = [&](int g) {
    const int b = g * blocks_per_group;
    return (payload[b * 100 + 2] | (payload[b * 100 + 3] << 8)) * 0.01;
  };
  for (size_t i = 0; i < points.size(); ++i) {
    const int g = infos[i].firing / sequencesPerBlock(model);
    const int l = infos[i].laser;
    double ours_extra_deg = 0, theirs_extra_deg = 0;  // interpolation added to the block azimuth
    if (model == Model::VLP16 && g == groups - 1) {
      ours_extra_deg = std::remainder(infos[i].sequence_azimuth_deg - block_az(g), 360.0);
      // Our within-sequence interpolation of this laser, from the decoder's own rate.
      const double gap = std::remainder(block_az(g) - block_az(g - 1), 360.0);
      ours_extra_deg += gap * static_cast<double>(laserFiringOffsetNs(model, l)) / (2.0 * sequencePeriodNs(model));
      theirs_extra_deg = 0;
    } else if (model == Model::VLP32C) {
      const double gap = g + 1 < groups ? std::remainder(block_az(g + 1) - block_az(g), 360.0)
                                        : std::remainder(block_az(g) - block_az(g - 1), 360.0);
      ours_extra_deg = gap * static_cast<double>(laserFiringOffsetNs(model, l)) / sequencePeriodNs(model);
      theirs_extra_deg = g + 1 < groups ? gap * l * 2304.0 / sequencePeriodNs(model) : 0.0;
    }
    const double d_rad = -(theirs_extra_deg - ours_extra_deg) * M_PI / 180.0;  // REP-103 turns the other way
    const float c = static_cast<float>(std::cos(d_rad)), s = static_cast<float>(std::sin(d_rad));
    const float x = points[i].x, y = points[i].y;
    points[i].x = c * x - s * y;
    points[i].y = s * x + c * y;
  }
}

Decoded decodeCapture(const std::filesystem::path& path, Model model, double cut_deg, int64_t max_gap_ns,
                      bool nebula_azimuth) {
  liwo::pcap::PcapReader reader;
  EXPECT_TRUE(reader.open(path.string())) << reader.error();
  DecoderConfig dc;
  dc.model = model;
  PacketDecoder decoder(dc);
  SweepAssemblerConfig ac;
  ac.cut_azimuth_deg = cut_deg;
  ac.max_gap_ns = max_gap_ns;
  SweepAssembler assembler(model, ac);
  Decoded out;
  liwo::pcap::UdpDatagram d;
  std::vector<liwo::Point> points;
  std::vector<PointInfo> infos;
  auto drain = [&] {
    while (auto h = assembler.pop()) {
      out.sweeps.push_back(*h.sweep);
      out.partial.push_back(h.partial);
      assembler.release(h);
    }
  };
  liwo::pcap::ReadStatus st;
  while ((st = reader.next(d)) == liwo::pcap::ReadStatus::Datagram) {
    if (d.dst_port != 2368) continue;
    ++out.data_packets;
    points.clear();
    infos.clear();
    const auto summary = decoder.decode(d.payload, d.t_ns, points, &infos);
    if (!summary) continue;
    if (nebula_azimuth) toNebulaAzimuth(model, d.payload, *summary, points, infos);
    assembler.add(*summary, points, infos);
    drain();
  }
  EXPECT_EQ(st, liwo::pcap::ReadStatus::End) << reader.error();
  assembler.flush();
  drain();
  out.decoder = decoder.stats();
  out.assembler = assembler.stats();
  return out;
}

struct Match {
  size_t ours = 0, theirs = 0;
  size_t ours_unmatched = 0, theirs_unmatched = 0;  // nearest neighbour farther than 1 cm
  double max_err_m = 0, mean_err_m = 0;             // over matched points
  double p50_err_m = 0, p99_err_m = 0;              // over all nebula points (5 cm = none within 5 cm)
};

Match compare(const std::vector<Eigen::Vector3f>& ours, const std::vector<Eigen::Vector3f>& theirs) {
  Match m;
  m.ours = ours.size();
  m.theirs = theirs.size();
  const Grid grid_ours(ours);
  double sum = 0;
  size_t matched = 0;
  std::vector<float> errs;
  for (const auto& p : theirs) {
    const float e = std::min(grid_ours.nearest(p), 0.05f);
    errs.push_back(e);
    if (e > 0.01f) {
      ++m.theirs_unmatched;
      continue;
    }
    sum += e;
    ++matched;
    m.max_err_m = std::max(m.max_err_m, static_cast<double>(e));
  }
  m.mean_err_m = matched ? sum / matched : 0;
  std::sort(errs.begin(), errs.end());
  if (!errs.empty()) {
    m.p50_err_m = errs[errs.size() / 2];
    m.p99_err_m = errs[errs.size() * 99 / 100];
  }
  const Grid grid_theirs(theirs);
  for (const auto& p : ours)
    if (grid_theirs.nearest(p) > 0.01f) ++m.ours_unmatched;
  return m;
}

std::vector<Eigen::Vector3f> xyzOf(const liwo::Sweep& s, float min_range_m) {
  std::vector<Eigen::Vector3f> v;
  for (const auto& p : s.points) {
    const Eigen::Vector3f q(p.x, p.y, p.z);
    if (q.norm() >= min_range_m) v.push_back(q);
  }
  return v;
}

void printMatch(const char* what, const Match& m) {
  std::printf(
      "%s: ours %zu pts, nebula %zu pts; nebula unmatched %zu (%.2f %%), ours unmatched %zu (%.2f %%); "
      "error of matched: max %.2f mm mean %.3f mm; of all: median %.3f mm, p99 %.2f mm\n",
      what, m.ours, m.theirs, m.theirs_unmatched, 100.0 * m.theirs_unmatched / m.theirs, m.ours_unmatched,
      100.0 * m.ours_unmatched / m.ours, 1e3 * m.max_err_m, 1e3 * m.mean_err_m, 1e3 * m.p50_err_m,
      1e3 * m.p99_err_m);
}

void expectTimesConsistent(const liwo::Sweep& s) {
  ASSERT_FALSE(s.points.empty());
  int64_t lo = s.points.front().t_ns, hi = lo;
  for (const auto& p : s.points) lo = std::min(lo, p.t_ns), hi = std::max(hi, p.t_ns);
  EXPECT_EQ(lo, s.t_begin_ns);
  EXPECT_EQ(hi, s.t_end_ns);
}

// VLP-16, dual return, cut at azimuth 0: our last whole rotation is nebula's last scan.
TEST(VelodyneReal, Vlp16DualMatchesNebulaLastScan) {
  LIWO_REQUIRE_SHARED_DATA(pcap, "velodyne/nebula_vlp16_dual.pcap");
  LIWO_REQUIRE_SHARED_DATA(pcd, "velodyne/nebula_vlp16_dual_last_scan.pcd");
  const PcdCloud ref = readPcd(pcd);
  ASSERT_EQ(ref.xyz.size(), 14831u);
  for (bool nebula_azimuth : {false, true}) {
    const Decoded dec = decodeCapture(pcap, Model::VLP16, 0.0, 0, nebula_azimuth);
    EXPECT_EQ(dec.data_packets, 603u);
    EXPECT_EQ(dec.decoder.packets, 603u);
    EXPECT_EQ(dec.decoder.wrong_model + dec.decoder.bad_block + dec.decoder.bad_size, 0u);
    EXPECT_EQ(dec.assembler.time_gaps + dec.assembler.azimuth_jumps, 0u);
    // Partial start, three whole rotations, partial end.
    ASSERT_EQ(dec.sweeps.size(), 5u);
    EXPECT_TRUE(dec.partial[0]);
    EXPECT_FALSE(dec.partial[1] || dec.partial[2] || dec.partial[3]);
    EXPECT_TRUE(dec.partial[4]);
    const liwo::Sweep& last = dec.sweeps[3];
    expectTimesConsistent(last);
    const double period_ms = (last.t_end_ns - last.t_begin_ns) * 1e-6;
    EXPECT_NEAR(period_ms, 100.0, 2.0);  // 600 rpm
    EXPECT_EQ(last.seq, 3u);
    // nebula drops returns closer than 0.5 m (its default minimum range); so do we, for the comparison.
    const Match m = compare(xyzOf(last, 0.5f), ref.xyz);
    printMatch(nebula_azimuth ? "VLP-16 dual, nebula azimuth convention" : "VLP-16 dual, as decoded", m);
    EXPECT_LT(std::abs(static_cast<double>(m.ours) - static_cast<double>(m.theirs)), 0.01 * m.theirs);
    if (nebula_azimuth) {
      EXPECT_LT(m.theirs_unmatched, m.theirs / 200);  // < 0.5 %
      EXPECT_LT(m.ours_unmatched, m.ours / 100);
      EXPECT_LT(m.mean_err_m, 0.0005);
    } else {
      EXPECT_LT(m.theirs_unmatched, m.theirs / 20);  // differences only where nebula skips interpolation
      EXPECT_LT(m.mean_err_m, 0.002);
    }
  }
}

// VLP-32C with a limited field of view (about 270 -> 90 deg through 0): nebula cuts at the start of the
// field of view, so we cut at 270 deg and tolerate the blind gap. nebula's last scan is the capture's first
// such rotation.
TEST(VelodyneReal, Vlp32cMatchesNebulaLastScan) {
  LIWO_REQUIRE_SHARED_DATA(pcap, "velodyne/nebula_vlp32c.pcap");
  LIWO_REQUIRE_SHARED_DATA(pcd, "velodyne/nebula_vlp32c_last_scan.pcd");
  const PcdCloud ref = readPcd(pcd);
  ASSERT_EQ(ref.xyz.size(), 26216u);
  for (bool nebula_azimuth : {false, true}) {
    const Decoded dec = decodeCapture(pcap, Model::VLP32C, 270.0, 60'000'000, nebula_azimuth);
    EXPECT_EQ(dec.decoder.packets, 379u);
    EXPECT_EQ(dec.decoder.wrong_model + dec.decoder.bad_block + dec.decoder.bad_size, 0u);
    EXPECT_GE(dec.decoder.azimuth_jumps, 4u);  // packets that straddle the blind part
    ASSERT_GE(dec.sweeps.size(), 5u);
    EXPECT_FALSE(dec.partial[1] || dec.partial[2] || dec.partial[3] || dec.partial[4]);
    for (const auto& s : dec.sweeps) expectTimesConsistent(s);
    EXPECT_NEAR((dec.sweeps[1].t_begin_ns - dec.sweeps[0].t_begin_ns) * 1e-6, 100.0, 2.0);
    const Match m = compare(xyzOf(dec.sweeps[0], 0.5f), ref.xyz);
    printMatch(nebula_azimuth ? "VLP-32C, nebula azimuth convention" : "VLP-32C, as decoded", m);
    EXPECT_LT(std::abs(static_cast<double>(m.ours) - static_cast<double>(m.theirs)), 0.01 * m.theirs);
    if (nebula_azimuth) {
      EXPECT_LT(m.theirs_unmatched, m.theirs / 200);
      EXPECT_LT(m.ours_unmatched, m.ours / 100);
      EXPECT_LT(m.mean_err_m, 0.0005);
    } else {
      EXPECT_LT(m.theirs_unmatched, m.theirs / 4);  // nebula's pair-firing simplification shows beyond ~4 m
      EXPECT_LT(m.mean_err_m, 0.005);
    }
  }
}

TEST(VelodyneReal, PositionPacketsYieldNmea) {
  LIWO_REQUIRE_SHARED_DATA(pcap, "velodyne/scanparser_vlp16_with_position_packets.pcap");
  liwo::pcap::PcapReader reader;
  ASSERT_TRUE(reader.open(pcap.string())) << reader.error();
  DecoderConfig dc;
  dc.model = Model::VLP16;
  PacketDecoder decoder(dc);
  std::vector<liwo::Point> points;
  size_t data = 0, position = 0;
  liwo::pcap::UdpDatagram d;
  liwo::pcap::ReadStatus st;
  while ((st = reader.next(d)) == liwo::pcap::ReadStatus::Datagram) {
    if (d.dst_port == 2368) {
      ++data;
      EXPECT_TRUE(decoder.decode(d.payload, d.t_ns, points).has_value());
      continue;
    }
    ASSERT_EQ(d.dst_port, 8308);
    ++position;
    const auto pos = parsePositionPacket(d.payload);
    ASSERT_TRUE(pos.has_value());
    EXPECT_EQ(pos->pps, PpsStatus::Locked);
    EXPECT_TRUE(pos->nmea.starts_with("$GPRMC,")) << pos->nmea;
    EXPECT_TRUE(liwo::nmea::checksumValid(pos->nmea));
    ASSERT_TRUE(pos->rmc.has_value()) << pos->nmea << " error " << static_cast<int>(pos->nmea_error);
    const auto& fix = *pos->rmc;
    EXPECT_TRUE(fix.valid);
    EXPECT_EQ(fix.year, 2021);
    EXPECT_EQ(fix.month, 5);
    EXPECT_EQ(fix.day, 20);
    EXPECT_EQ(fix.hour, 8);
    EXPECT_NEAR(fix.latitude_deg, 49.0 + 50.1438294 / 60.0, 1e-6);
    EXPECT_NEAR(fix.longitude_deg, 24.0 + 0.7076132 / 60.0, 1e-6);
    // The sensor's microseconds past the hour agree with the sentence's minute and second (GPS-synchronised).
    const double sentence_s = fix.minute * 60.0 + fix.second;
    const double sensor_s = pos->timestamp_us * 1e-6;
    EXPECT_GE(sensor_s - sentence_s, 0.0);
    EXPECT_LT(sensor_s - sentence_s, 1.5);
  }
  // The capture's last record (the 37th position packet) is cut short: a clear error naming its offset.
  EXPECT_EQ(st, liwo::pcap::ReadStatus::Error);
  EXPECT_NE(reader.error().find("truncated record data"), std::string::npos) << reader.error();
  EXPECT_NE(reader.error().find("offset 72426"), std::string::npos) << reader.error();
  EXPECT_EQ(data, 41u);
  EXPECT_EQ(position, 36u);
  EXPECT_EQ(decoder.stats().packets, 41u);
  EXPECT_GT(points.size(), 41u * 200);
}

}  // namespace
