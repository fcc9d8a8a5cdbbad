// SensorClock: each IMU datagram gives diff = sensor time - host receive time = offset - transport delay. The
// largest diff of the window is the sample with the least delay, the best estimate of the offset (the minimal
// delay itself cannot be observed and is absorbed: host stamps map to "sensor time as if sent just now").
#include <algorithm>
#include <cstdlib>
#include <limits>
#include <liwo/daemon/receivers.hpp>

namespace liwo::daemon {

void SensorClock::reanchor(int64_t diff_ns, int64_t host_rx_ns) {
  used_.fill(false);
  current_ = 0;
  best_ns_[0] = diff_ns;
  used_[0] = true;
  bucket_start_ns_ = host_rx_ns;
  offset_ns_.store(diff_ns, std::memory_order_release);
}

void SensorClock::observe(int64_t sensor_t_ns, int64_t host_rx_ns) {
  const int64_t diff_ns = sensor_t_ns - host_rx_ns;
  if (!known_.load(std::memory_order_relaxed)) {
    reanchor(diff_ns, host_rx_ns);
    known_.store(true, std::memory_order_release);
    return;
  }
  const int64_t offset_ns = offset_ns_.load(std::memory_order_relaxed);
  // A sensor clock step (or a host clock step, e.g. NTP) moves every later diff: follow it at once.
  if (std::llabs(diff_ns - offset_ns) > kJumpNs || host_rx_ns < bucket_start_ns_ - kJumpNs) {
    reanchor(diff_ns, host_rx_ns);
    jumps_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  // Open new buckets for the host time that passed; after a long silence every old bucket is gone.
  int opened = 0;
  while (host_rx_ns - bucket_start_ns_ >= kBucketNs) {
    if (++opened > kBuckets) {
      used_.fill(false);
      bucket_start_ns_ = host_rx_ns;
      break;
    }
    current_ = (current_ + 1) % kBuckets;
    used_[current_] = false;
    bucket_start_ns_ += kBucketNs;
  }
  if (!used_[current_] || diff_ns > best_ns_[current_]) best_ns_[current_] = diff_ns;
  used_[current_] = true;
  int64_t best = std::numeric_limits<int64_t>::min();
  for (int i = 0; i < kBuckets; ++i)
    if (used_[i]) best = std::max(best, best_ns_[i]);
  if (best != offset_ns) offset_ns_.store(best, std::memory_order_release);
}

}  // namespace liwo::daemon
