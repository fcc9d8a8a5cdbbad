#include "liwo/tools/recording_reader.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <fstream>
#include <stdexcept>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/dbc.hpp"

namespace liwo {

velodyne::DecoderConfig lidarDecoderConfig(const LidarManifest& m) {
  velodyne::DecoderConfig c;
  const auto model = velodyne::modelFromName(m.model);
  if (!model) throw std::runtime_error("manifest: lidar.model '" + m.model + "' is not VLP16, VLP32C or HDL32E");
  c.model = *model;
  c.returns = velodyne::ReturnSelect::All;
  c.time_source = velodyne::TimeSource::SensorTopOfHour;
  return c;
}

WheelDecoderConfig wheelDecoderConfig(const WheelManifest& m) {
  WheelDecoderConfig c;
  c.message_name = m.message;
  c.left_signal = m.signal_left;
  c.right_signal = m.signal_right;
  c.counter_signal = m.signal_counter;
  c.checksum_signal = m.signal_checksum;
  c.checksum = m.signal_checksum.empty() ? WheelChecksumKind::None : WheelChecksumKind::LiwoSum8;
  c.track_width_m = m.track_width_m;
  if (m.kind == "pulse") {
    c.kind = WheelSignalKind::PulseCounter;
    c.ticks_per_rev = m.ticks_per_rev;
    c.left_diameter_m = m.diameter_left_m;
    c.right_diameter_m = m.diameter_right_m;
  } else if (m.kind == "speed") {
    c.kind = WheelSignalKind::Speed;
  } else {
    throw std::runtime_error("manifest: wheel.kind '" + m.kind + "' is not pulse or speed");
  }
  return c;
}

Extrinsics recordingExtrinsics(const RecordingManifest& m) {
  Extrinsics e;
  e.T_imu_lidar = m.lidar.T_imu_lidar;
  e.T_imu_wheel = m.wheel.T_imu_wheel;
  e.T_imu_vehicle = m.T_imu_vehicle;
  return e;
}

eval::Trajectory recordingGroundTruth(const std::filesystem::path& dir_or_manifest, OutputFrame frame) {
  const auto manifest_path =
      std::filesystem::is_directory(dir_or_manifest) ? dir_or_manifest / "manifest.yaml" : dir_or_manifest;
  const RecordingManifest m = loadManifest(manifest_path);
  if (m.ground_truth.empty()) return {};
  eval::Trajectory gt = eval::readTum(resolveInRecording(manifest_path, m.ground_truth));
  const Extrinsics e = recordingExtrinsics(m);
  const OutputFrame held = m.ground_truth_frame == "imu" ? OutputFrame::kImu : OutputFrame::kVehicle;
  if (held == frame) return gt;
  // T_w_want = T_w_held * T_held_imu * T_imu_want
  const Eigen::Isometry3d T = imuToFrame(e, held).inverse() * imuToFrame(e, frame);
  for (eval::StampedPose& s : gt) {
    const Eigen::Quaterniond q = s.q.normalized();
    s.p = s.p + q * T.translation();
    s.q = (q * Eigen::Quaterniond(T.linear())).normalized();
  }
  return gt;
}

RecordingReader::RecordingReader(const std::filesystem::path& dir_or_manifest, int slices_per_rotation,
                                 std::optional<double> cut_azimuth_deg) {
  manifest_path_ =
      std::filesystem::is_directory(dir_or_manifest) ? dir_or_manifest / "manifest.yaml" : dir_or_manifest;
  manifest_ = loadManifest(manifest_path_);
  const velodyne::DecoderConfig dc = lidarDecoderConfig(manifest_.lidar);
  decoder_ = std::make_unique<velodyne::PacketDecoder>(dc);
  velodyne::SweepAssemblerConfig sc;
  sc.slices_per_rotation = std::max(1, slices_per_rotation);
  sc.cut_azimuth_deg = cut_azimuth_deg.value_or(0.0);
  cut_azimuth_deg_ = sc.cut_azimuth_deg;
  assembler_ = std::make_unique<velodyne::SweepAssembler>(dc.model, sc);
  loadImuAndWheel();
  const auto pcap_path = resolveInRecording(manifest_path_, manifest_.lidar_imu_pcap);
  if (!pcap_.open(pcap_path.string())) throw std::runtime_error(pcap_.error());
}

RecordingReader::~RecordingReader() = default;

void RecordingReader::loadImuAndWheel() {
  // IMU: one pass over the pcap for the IMU port only.
  const auto pcap_path = resolveInRecording(manifest_path_, manifest_.lidar_imu_pcap);
  pcap::PcapReader r;
  if (!r.open(pcap_path.string())) throw std::runtime_error(r.error());
  ImuStream stream;
  pcap::UdpDatagram d;
  pcap::ReadStatus st;
  while ((st = r.next(d)) == pcap::ReadStatus::Datagram) {
    if (d.dst_port != manifest_.imu.port) continue;
    if (auto s = stream.push(d.payload)) {
      s->t_ns += manifest_.imu.time_offset_ns;
      imu_.push_back(*s);
    }
  }
  if (st == pcap::ReadStatus::Error) throw std::runtime_error(r.error());
  stats_.imu = stream.stats();

  // Wheels: the candump log through the DBC; a recording without wheel log runs without wheels.
  if (manifest_.wheels_log.empty()) return;
  const auto log_path = resolveInRecording(manifest_path_, manifest_.wheels_log);
  if (!std::filesystem::exists(log_path)) return;
  const DbcDatabase db = loadDbc(resolveInRecording(manifest_path_, manifest_.wheel.dbc));
  WheelDecoder wheels(db, wheelDecoderConfig(manifest_.wheel));
  std::ifstream in(log_path);
  if (!in) throw std::runtime_error("cannot open " + log_path.string());
  CandumpReader reader(in);
  CandumpRecord rec;
  while (reader.next(rec)) {
    if (!manifest_.wheel.iface.empty() && rec.iface != manifest_.wheel.iface) continue;
    if (!wheels.matches(rec.frame)) continue;
    if (auto s = wheels.push(rec.frame)) {
      s->t_ns += manifest_.wheel.time_offset_ns;
      wheel_.push_back(*s);
    }
  }
  stats_.wheel = wheels.stats();
  stats_.wheel_bad_lines = reader.errorCount();
}

bool RecordingReader::popReady(Sweep& out) {
  velodyne::SweepHandle h = assembler_->pop();
  if (!h) return false;
  out.seq = h.sweep->seq;
  out.points = h.sweep->points;
  const int64_t off = manifest_.lidar.time_offset_ns;
  out.t_begin_ns = h.sweep->t_begin_ns + off;
  out.t_end_ns = h.sweep->t_end_ns + off;
  if (off != 0)
    for (Point& p : out.points) p.t_ns += off;
  assembler_->release(h);
  return true;
}

bool RecordingReader::nextSweep(Sweep& out) {
  if (popReady(out)) return true;
  pcap::UdpDatagram d;
  while (!flushed_) {
    const pcap::ReadStatus st = pcap_.next(d);
    if (st == pcap::ReadStatus::Error) throw std::runtime_error(pcap_.error());
    if (st == pcap::ReadStatus::End) {
      assembler_->flush();
      flushed_ = true;
      break;
    }
    if (d.dst_port == manifest_.lidar.port) {
      assembler_->addPacket(*decoder_, d.payload, d.t_ns);
      stats_.lidar = decoder_->stats();
      stats_.sweeps = assembler_->stats();
      if (popReady(out)) return true;
    } else if (d.dst_port != manifest_.imu.port && d.dst_port != manifest_.lidar.position_port) {
      ++stats_.other_datagrams;
    }
  }
  stats_.lidar = decoder_->stats();
  stats_.sweeps = assembler_->stats();
  return popReady(out);
}

}  // namespace liwo
