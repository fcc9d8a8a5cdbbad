#pragma once
// The 1 Hz health report: what liwod publishes on the status topic and summarises in systemd's STATUS= line.
#include <cstdint>
#include <liwo/daemon/config.hpp>
#include <string>
#include <vector>

namespace liwo::daemon {

enum class EstimatorState { kInitialising, kTracking, kDegraded, kLost };
std::string_view estimatorStateName(EstimatorState s);

struct SensorReport {
  std::string name;  // lidar, imu, wheel
  double rate_hz = 0.0;
  uint64_t received = 0;
  uint64_t dropped = 0;
  uint32_t queue_depth = 0;
  uint32_t queue_capacity = 0;
};

// CLOCK_MONOTONIC stamps of one sweep along the pipeline.
struct StageStamps {
  uint64_t seq = 0;
  int64_t received_ns = 0;   // last packet of the sweep arrived
  int64_t dequeued_ns = 0;   // estimator took it
  int64_t estimated_ns = 0;  // estimator returned
  int64_t published_ns = 0;  // odometry written
};

struct StatusReport {
  int64_t stamp_ns = 0;  // CLOCK_REALTIME
  EstimatorState state = EstimatorState::kInitialising;
  Mode mode = Mode::kLio;
  std::vector<SensorReport> sensors;
  uint64_t sweeps_processed = 0;
  uint64_t sweeps_dropped = 0;
  uint64_t deadline_misses = 0;
  uint64_t imu_overflows = 0;
  uint64_t wheel_overflows = 0;
  double latency_p50_ms = 0.0;  // over the last report period; 0 when no sweep was processed
  double latency_p95_ms = 0.0;
  double latency_p99_ms = 0.0;
  double latency_max_ms = 0.0;
  StageStamps last;
  std::string message;
};

// One line for systemd STATUS= and the log.
std::string statusLine(const StatusReport& r);

// Latencies of one report period with their percentiles. Single-threaded (the estimator thread owns it);
// storage is reserved up front, samples beyond capacity replace the oldest.
class LatencyWindow {
 public:
  explicit LatencyWindow(size_t capacity = 4096);
  void add(double ms);
  size_t size() const { return count_ < values_.size() ? count_ : values_.size(); }
  // Nearest-rank percentile (p in [0, 100]) of the samples since the last reset; 0 when empty.
  double percentile(double p);
  double max() const { return max_ms_; }
  void reset();

 private:
  std::vector<double> values_;
  std::vector<double> scratch_;
  size_t count_ = 0;
  double max_ms_ = 0.0;
};

}  // namespace liwo::daemon
