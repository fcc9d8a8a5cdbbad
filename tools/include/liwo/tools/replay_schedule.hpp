#pragma once
// The replay schedule: the pcap's UDP datagrams and the candump log's CAN frames of a recording merged into one
// stream in recorded-time order, read incrementally (a long recording is never held in memory).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "liwo/drivers/can_frame.hpp"
#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/tools/recording.hpp"

namespace liwo::replay {

// What a scheduled item is, by its destination port (datagrams) or by being a CAN frame.
enum class Stream { Lidar, LidarPosition, Imu, Wheel, Other };
inline constexpr int kStreamCount = 5;
std::string_view streamName(Stream s);

struct Event {
  int64_t t_ns = 0;  // recorded time (pcap record time / candump time), ns since the Unix epoch
  Stream stream = Stream::Other;
  uint16_t port = 0;           // datagrams: destination port
  std::vector<uint8_t> bytes;  // datagrams: payload
  CanFrame frame;              // Wheel: the frame
};

// Which stream a datagram to `port` belongs to, per the manifest.
Stream classifyPort(const RecordingManifest& m, uint16_t port);

// Streaming two-way merge of lidar_imu.pcap and wheels.log. Equal times: the datagram first.
class Schedule {
 public:
  // Opens both files named by the manifest (wheels.log may be absent or "" in the manifest: no CAN frames).
  // Throws std::runtime_error naming the file when one cannot be opened.
  Schedule(const RecordingManifest& m, const std::filesystem::path& manifest_path);
  // The next event in time order; false at the end. Throws std::runtime_error on a corrupt pcap (after
  // delivering what came before the corruption).
  bool next(Event& out);
  int64_t candumpBadLines() const { return candump_ ? candump_->errorCount() : 0; }
  const pcap::ReaderStats& pcapStats() const { return pcap_.stats(); }

 private:
  void pullPcap();
  void pullCan();

  RecordingManifest manifest_;
  std::string pcap_path_;
  pcap::PcapReader pcap_;
  std::ifstream can_file_;
  std::unique_ptr<CandumpReader> candump_;
  bool have_dgram_ = false, have_frame_ = false;
  Event dgram_;
  CandumpRecord frame_;
};

// One pass over the recording: its time span and what it holds (for --loop periods, --print-config).
struct ScheduleSummary {
  int64_t first_ns = 0, last_ns = 0;  // over every event (0, 0 when empty)
  uint64_t counts[kStreamCount] = {};
  int64_t imu_first_seq = -1, imu_last_seq = -1;  // sequence numbers of the first/last valid IMU datagrams
};
// Summary of the events with recorded time in [from_ns, to_ns).
ScheduleSummary summarise(const RecordingManifest& m, const std::filesystem::path& manifest_path,
                          int64_t from_ns = INT64_MIN, int64_t to_ns = INT64_MAX);

}  // namespace liwo::replay
