// Streaming merge of a recording's pcap and candump log into one time-ordered schedule.
#include "liwo/tools/replay_schedule.hpp"

#include <stdexcept>

#include "liwo/drivers/imu_datagram.hpp"

namespace liwo::replay {

std::string_view streamName(Stream s) {
  switch (s) {
    case Stream::Lidar:
      return "lidar";
    case Stream::LidarPosition:
      return "lidar_position";
    case Stream::Imu:
      return "imu";
    case Stream::Wheel:
      return "wheel";
    case Stream::Other:
      break;
  }
  return "other";
}

Stream classifyPort(const RecordingManifest& m, uint16_t port) {
  if (port == m.lidar.port) return Stream::Lidar;
  if (port == m.lidar.position_port) return Stream::LidarPosition;
  if (port == m.imu.port) return Stream::Imu;
  return Stream::Other;
}

Schedule::Schedule(const RecordingManifest& m, const std::filesystem::path& manifest_path) : manifest_(m) {
  pcap_path_ = resolveInRecording(manifest_path, m.lidar_imu_pcap).string();
  if (!pcap_.open(pcap_path_)) throw std::runtime_error(pcap_path_ + ": " + pcap_.error());
  if (!m.wheels_log.empty()) {
    const auto log_path = resolveInRecording(manifest_path, m.wheels_log);
    if (std::filesystem::exists(log_path)) {
      can_file_.open(log_path);
      if (!can_file_) throw std::runtime_error(log_path.string() + ": cannot open");
      candump_ = std::make_unique<CandumpReader>(can_file_);
    }
  }
  pullPcap();
  pullCan();
}

void Schedule::pullPcap() {
  pcap::UdpDatagram d;
  const pcap::ReadStatus st = pcap_.next(d);
  if (st == pcap::ReadStatus::Error) throw std::runtime_error(pcap_path_ + ": " + pcap_.error());
  have_dgram_ = st == pcap::ReadStatus::Datagram;
  if (!have_dgram_) return;
  dgram_.t_ns = d.t_ns;
  dgram_.port = d.dst_port;
  dgram_.stream = classifyPort(manifest_, d.dst_port);
  dgram_.bytes.assign(d.payload.begin(), d.payload.end());
}

void Schedule::pullCan() {
  have_frame_ = candump_ != nullptr && candump_->next(frame_);
}

bool Schedule::next(Event& out) {
  if (!have_dgram_ && !have_frame_) return false;
  if (have_dgram_ && (!have_frame_ || dgram_.t_ns <= frame_.frame.t_ns)) {
    out.t_ns = dgram_.t_ns;
    out.stream = dgram_.stream;
    out.port = dgram_.port;
    out.bytes.swap(dgram_.bytes);  // the buffers circulate: no allocation per datagram in steady state
    pullPcap();
    return true;
  }
  out.t_ns = frame_.frame.t_ns;
  out.stream = Stream::Wheel;
  out.port = 0;
  out.bytes.clear();
  out.frame = frame_.frame;
  pullCan();
  return true;
}

ScheduleSummary summarise(const RecordingManifest& m, const std::filesystem::path& manifest_path, int64_t from_ns,
                          int64_t to_ns) {
  ScheduleSummary s;
  Schedule sched(m, manifest_path);
  Event e;
  bool any = false;
  while (sched.next(e)) {
    if (e.t_ns < from_ns || e.t_ns >= to_ns) continue;
    if (!any) s.first_ns = e.t_ns;
    any = true;
    s.last_ns = e.t_ns;
    ++s.counts[static_cast<int>(e.stream)];
    if (e.stream == Stream::Imu) {
      if (const auto d = decodeImuDatagram(e.bytes)) {
        if (s.imu_first_seq < 0) s.imu_first_seq = d->seq;
        s.imu_last_seq = d->seq;
      }
    }
  }
  return s;
}

}  // namespace liwo::replay
