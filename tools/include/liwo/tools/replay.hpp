#pragma once
// liwo-replay's engine: the Planner turns a recording (schedule + options + fault plan) into packets with
// wall-clock deadlines relative to the replay's start; run() sends them at those absolute deadlines
// (clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC, then a short spin) and measures its own jitter.
#include <array>
#include <atomic>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "liwo/drivers/can_frame.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/replay_faults.hpp"
#include "liwo/tools/replay_schedule.hpp"
#include "liwo/tools/replay_time.hpp"

namespace liwo::replay {

struct Options {
  std::filesystem::path recording;  // folder or manifest.yaml
  double rate = 1.0;                // 0.1..10
  bool loop = false;
  double start_s = 0.0;                                      // from the recording's first event
  std::optional<double> duration_s;                          // of recorded time; none = to the end
  bool send[kStreamCount] = {true, true, true, true, true};  // --only (Other only when --only is not given)
  std::string can_iface = "vcan0";
  std::string dest = "127.0.0.1";
  int port_offset = 0;            // added to every UDP destination port (several replays side by side, tests)
  bool keep_sensor_time = false;  // packets leave byte-identical to the recording (apart from faults)
  FaultPlan faults;
  int64_t spin_ns = 150'000;  // wake this long before a deadline and spin the rest
  bool enabled(Stream s) const { return send[static_cast<int>(s)]; }
};

// Parses "--only lidar,imu,wheel" into opt.send; throws std::invalid_argument on an unknown name.
void parseOnly(const std::string& list, Options& opt);

// One packet to send.
struct Packet {
  int64_t deadline_ns = 0;  // wall ns after the replay's start
  Stream stream = Stream::Other;
  uint16_t port = 0;
  std::vector<uint8_t> bytes;  // UDP payload
  CanFrame frame;              // Wheel
};

// Per-loop bookkeeping of the recording window.
struct Window {
  int64_t begin_ns = 0, end_ns = 0;  // recorded time [begin, end)
  int64_t period_ns = 0;             // loop k is shifted by k * period in recorded time
  uint32_t imu_seq_period = 0;       // and its IMU sequence numbers by k * this
  ScheduleSummary summary;
};
// The window the options select (one pass over the recording); throws std::runtime_error when it is empty.
Window selectWindow(const RecordingManifest& m, const std::filesystem::path& manifest_path, const Options& opt);

class Planner {
 public:
  // Throws std::runtime_error (files, empty window) or std::invalid_argument (fault plan vs recording).
  Planner(const Options& opt, const RecordingManifest& m, const std::filesystem::path& manifest_path);
  // The next packet in deadline order; false at the end (never, with --loop, until stop()).
  bool next(Packet& out);
  const FaultCounts& faults() const { return counts_; }
  const Window& window() const { return window_; }
  int loopsStarted() const { return loop_ + 1; }

 private:
  bool pullEvent(Event& e);  // next event inside the window, across loops
  void transform(Packet& p, int64_t t_rec_ns);

  Options opt_;
  RecordingManifest manifest_;
  std::filesystem::path manifest_path_;
  Window window_;
  std::unique_ptr<Schedule> schedule_;
  int loop_ = 0;
  Event event_;
  std::deque<Packet> ready_;        // duplicates and released reorders go out right after their packet
  std::optional<Packet> held_imu_;  // a reordered datagram waiting for the next clean one
  FaultRandom imu_rng_, wheel_rng_;
  WheelFaults wheel_faults_;
  bool wheel_faults_on_ = false;
  FaultCounts counts_;
};

// Send-time minus deadline: 0.1 us bins up to 20 ms, 10 us bins up to 2 s, one overflow bin beyond (max exact).
class JitterStats {
 public:
  void add(int64_t late_ns);
  uint64_t count() const { return count_; }
  double percentileUs(double q) const;  // 0 when empty
  double maxUs() const { return 1e-3 * static_cast<double>(max_ns_); }
  double minUs() const { return 1e-3 * static_cast<double>(min_ns_); }
  uint64_t early() const { return early_; }  // sent before the deadline (should be 0)

 private:
  static constexpr int64_t kFineNs = 100, kFineEndNs = 20'000'000, kCoarseNs = 10'000,
                           kCoarseEndNs = 2'000'000'000;
  static constexpr size_t kFine = kFineEndNs / kFineNs, kBins = kFine + (kCoarseEndNs - kFineEndNs) / kCoarseNs;
  static size_t binOf(int64_t late_ns);
  static int64_t binUpperNs(size_t bin);
  std::vector<uint64_t> bins_ = std::vector<uint64_t>(kBins + 1, 0);
  uint64_t count_ = 0, early_ = 0;
  int64_t max_ns_ = 0, min_ns_ = 0;
};

struct StreamCounts {
  uint64_t sent = 0, send_errors = 0, bytes = 0;
};

struct Report {
  std::array<StreamCounts, kStreamCount> streams{};
  FaultCounts faults;
  JitterStats jitter;
  int loops = 0;
  double wall_s = 0.0;
  double rate = 1.0;
  bool interrupted = false;
  std::string scheduling = "SCHED_OTHER";  // how the sender ran (set by the caller)
};

// Where packets go: UDP to dest:port and CAN frames onto the interface. Either may be empty when unused.
struct Transport {
  std::function<bool(uint16_t port, std::span<const uint8_t> bytes)> udp;
  std::function<bool(const CanFrame& f)> can;
};

// Sends every packet at its deadline; stops early when *stop becomes true (SIGINT). Returns the report.
Report run(Planner& planner, const Transport& transport, const Options& opt, const std::atomic<bool>* stop);

std::string formatReport(const Report& r);  // human-readable, several lines
std::string reportJson(const Report& r);

}  // namespace liwo::replay
