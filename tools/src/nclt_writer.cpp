// Recording -> NCLT layout (see nclt_writer.hpp).
#include "liwo/tools/nclt_writer.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/tools/output_file.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/tools/import.hpp"
#include "liwo/tools/recording_reader.hpp"

namespace liwo::nclt {
namespace fs = std::filesystem;

namespace {

using tools::closeOutputFile;
using tools::openOutputFile;

int64_t utime(int64_t t_ns) { return static_cast<int64_t>(std::llround(static_cast<double>(t_ns) * 1e-3)); }

template <typename T>
void put(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // little-endian host, as the reader assumes
  out.append(b, sizeof(T));
}

}  // namespace

LayoutWriterStats writeNcltLayout(const fs::path& recording_dir, const fs::path& out_dir) {
  const RecordingReader rec(recording_dir);
  const RecordingManifest& m = rec.manifest();
  fs::create_directories(out_dir / "sensors");
  fs::create_directories(out_dir / "velodyne_data");
  fs::create_directories(out_dir / "ground_truth");
  LayoutWriterStats st;
  const Eigen::Matrix3d F = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();  // REP-103 <-> x fwd, y right, z down

  {
    const fs::path p = out_dir / "sensors/ms25.csv";
    std::ofstream f = openOutputFile(p);
    for (const ImuSample& s : rec.imu()) {
      const Eigen::Vector3d a = F * s.acc_mps2, g = F * s.gyro_radps;
      f << fmt::format("{},0,0,0,{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}\n", utime(s.t_ns), a.x(), a.y(), a.z(),
                       g.x(), g.y(), g.z());
      ++st.imu_samples;
    }
    closeOutputFile(f, p);
  }
  {
    const fs::path p = out_dir / "sensors/wheels.csv";
    std::ofstream f = openOutputFile(p);
    for (const WheelSample& w : rec.wheel()) {
      f << fmt::format("{},{:.9g},{:.9g}\n", utime(w.t_ns), w.left_mps, w.right_mps);
      ++st.wheel_samples;
    }
    closeOutputFile(f, p);
  }

  // LiDAR: one hits packet per data packet.
  const Eigen::Isometry3d T = import::ncltTImuLidar().inverse() * m.lidar.T_imu_lidar;
  pcap::PcapReader pcap;
  const fs::path pcap_path = resolveInRecording(recording_dir / "manifest.yaml", m.lidar_imu_pcap);
  if (!pcap.open(pcap_path.string())) throw std::runtime_error(pcap.error());
  velodyne::PacketDecoder decoder(lidarDecoderConfig(m.lidar));
  const fs::path hits_path = out_dir / "velodyne_data/velodyne_hits.bin";
  std::ofstream hits = openOutputFile(hits_path);
  std::vector<Point> pts;
  std::string packet;
  pcap::UdpDatagram d;
  for (;;) {
    const pcap::ReadStatus rs = pcap.next(d);
    if (rs == pcap::ReadStatus::End) break;
    if (rs == pcap::ReadStatus::Error) throw std::runtime_error(pcap.error());
    if (d.dst_port != m.lidar.port) continue;
    pts.clear();
    const auto summary = decoder.decode(d.payload, d.t_ns, pts);
    if (!summary || pts.empty()) continue;
    std::string body;
    uint32_t n = 0;
    for (const Point& q : pts) {
      const Eigen::Vector3d v = T * q.xyz();
      uint16_t raw[3];
      bool ok = true;
      for (int k = 0; k < 3; ++k) {
        const double r = std::round((v[k] + 100.0) / 0.005);
        ok = ok && r >= 0.0 && r <= 65535.0;
        raw[k] = ok ? static_cast<uint16_t>(r) : 0;
      }
      if (!ok) {
        ++st.out_of_range;
        continue;
      }
      for (uint16_t r : raw) put(body, r);
      put(body, static_cast<uint8_t>(std::clamp(std::lround(q.intensity), 0L, 255L)));
      put(body, static_cast<uint8_t>(q.ring));
      ++n;
    }
    packet.clear();
    for (int k = 0; k < 4; ++k) put(packet, uint16_t{0xAD9C});
    put(packet, n);
    put(packet, static_cast<uint64_t>(utime(summary->t_first_ns + m.lidar.time_offset_ns)));
    put(packet, uint32_t{0});
    hits.write(packet.data(), static_cast<std::streamsize>(packet.size()));
    hits.write(body.data(), static_cast<std::streamsize>(body.size()));
    ++st.packets;
    st.points += n;
  }
  closeOutputFile(hits, hits_path);

  // Ground truth: the IMU (NCLT's body) in north-east-down, body x forward, y right, z down on both sides.
  const eval::Trajectory gt = recordingGroundTruth(recording_dir, OutputFrame::kImu);
  if (!gt.empty()) {
    const fs::path p = out_dir / "ground_truth/groundtruth_2012-01-08.csv";
    std::ofstream f = openOutputFile(p);
    for (const eval::StampedPose& s : gt) {
      const Eigen::Vector3d xyz = F * s.p;
      const Eigen::Matrix3d R = F * s.q.normalized().toRotationMatrix() * F;
      const Eigen::Vector3d hpr = R.eulerAngles(2, 1, 0);  // R = Rz(heading) Ry(pitch) Rx(roll)
      f << fmt::format("{},{:.9f},{:.9f},{:.9f},{:.12f},{:.12f},{:.12f}\n",
                       static_cast<int64_t>(std::llround(s.t_s * 1e6)), xyz.x(), xyz.y(), xyz.z(), hpr.z(), hpr.y(),
                       hpr.x());
      ++st.poses;
    }
    closeOutputFile(f, p);
  }
  return st;
}

}  // namespace liwo::nclt
