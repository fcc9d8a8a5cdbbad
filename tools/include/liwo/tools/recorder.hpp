#pragma once
// liwo-record's core: live UDP datagrams (kernel receive stamps) into lidar_imu.pcap and SocketCAN frames (kernel
// stamps) into wheels.log, as a recording folder (docs/recording.md, "Recording live"). Datagrams of all ports
// go to the pcap in capture-time order; files are flushed every flush_ms and fsync'ed on rotation and at the end,
// so a crash loses at most the last flush_ms; a write error stops the recording with the errno text.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/socketcan.hpp"
#include "liwo/drivers/udp_receiver.hpp"
#include "liwo/tools/recording.hpp"

namespace liwo::record {

struct RecorderOptions {
  std::filesystem::path dir;                // the recording folder: created; must not exist or be empty
  std::string bind_address = "0.0.0.0";     // IPv4 address the UDP sockets bind to
  std::vector<uint16_t> udp_ports;          // one socket each
  std::string can_iface;                    // "" = no CAN (wheels.log stays empty)
  uint64_t max_file_bytes = 0;              // rotate when a file would exceed this; 0 = never
  int flush_ms = 200;                       // data reaches the files at least this often
  std::filesystem::path manifest_template;  // "" = no manifest.yaml; else copied with the file names set
};

struct PortStats {
  uint16_t port = 0;
  UdpReceiverStats rx;
};

struct RecorderStats {
  std::vector<PortStats> ports;
  uint64_t datagrams_written = 0;  // into the pcap files (all ports, all parts)
  uint64_t can_frames = 0;         // data frames into wheels.log
  uint64_t can_error_frames = 0;   // bus error frames seen (counted, not logged)
  std::string can_iface;           // "" when CAN is not recorded
  SocketCanStats can;
  uint64_t flushes = 0;
  int parts = 0;  // recording folders written (1 + rotations)
};

// The folder of rotation part k (1-based): DIR itself for 1, then DIR.0002, DIR.0003, ...
std::filesystem::path partFolder(const std::filesystem::path& dir, int part);

class Recorder {
 public:
  // Binds the sockets, opens the CAN interface, then creates the first folder (so once DIR/lidar_imu.pcap exists
  // the sockets are receiving). Throws std::runtime_error (std::system_error, SocketCanError, ManifestError).
  explicit Recorder(RecorderOptions options);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Records until stop_fd (a signalfd or eventfd) is readable: true; false after a write error (error()).
  // stop_fd is only polled, never read.
  bool run(int stop_fd);
  // Writes what is held, flushes, fsyncs and closes the files; false on a write error. Idempotent.
  bool finish();

  const RecorderStats& stats();
  const std::string& error() const { return error_; }
  const std::vector<std::filesystem::path>& folders() const { return folders_; }

 private:
  struct Held {
    int64_t t_ns = 0;
    pcap::Endpoint src, dst;
    std::vector<uint8_t> payload;
  };

  bool openPart();
  bool closePart();
  void drainUdp(bool& complete);
  void drainCan();
  bool release(int64_t up_to_ns);  // writes held datagrams stamped <= up_to_ns, in time order
  bool writeDatagram(const Held& h);
  bool writeCanLine(const std::string& line);
  bool flush();
  bool fail(const std::string& what);

  RecorderOptions opt_;
  uint32_t bind_ip_ = 0;
  std::vector<std::unique_ptr<UdpReceiver>> rx_;
  std::unique_ptr<SocketCan> can_;
  bool have_manifest_ = false;
  RecordingManifest manifest_;
  std::filesystem::path dbc_source_;

  pcap::PcapWriter pcap_;
  int wheels_fd_ = -1;
  std::string wheels_pending_;
  uint64_t pcap_bytes_ = 0, wheels_bytes_ = 0;  // in the current part
  std::vector<Held> held_;
  int64_t watermark_ns_ = 0;  // every datagram stamped before this has been received
  bool finished_ = false;
  std::string error_;
  std::vector<std::filesystem::path> folders_;
  RecorderStats stats_;
};

// The statistics as a few human-readable lines.
std::string statsText(const RecorderStats& s);

}  // namespace liwo::record
