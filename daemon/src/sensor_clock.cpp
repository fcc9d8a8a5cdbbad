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

int64_t SensorClock::observe(int64_t sensor_t_ns, int64_t host_rx_ns, int64_t host_mono_ns) {
  // Whether the host's CLOCK_REALTIME stepped since the last sample (CLOCK_MONOTONIC never does).
  bool host_stepped = false;
  if (host_mono_ns != INT64_MIN) {
    const int64_t real_minus_mono_ns = host_rx_ns - host_mono_ns;
    host_stepped = have_mono_ && std::llabs(real_minus_mono_ns - real_minus_mono_ns_) > kJumpNs / 2;
    real_minus_mono_ns_ = real_minus_mono_ns;
    have_mono_ = true;
  }
  const int64_t t_ns = sensor_t_ns + correction_ns_;
  const int64_t diff_ns = t_ns - host_rx_ns;
  if (!known_.load(std::memory_order_relaxed)) {
    reanchor(diff_ns, host_rx_ns);
    known_.store(true, std::memory_order_release);
    return t_ns;
  }
  const int64_t offset_ns = offset_ns_.load(std::memory_order_relaxed);
  if (host_stepped || host_rx_ns < bucket_start_ns_ - kJumpNs) {
    // The host clock moved under a steady sensor: the same sensor times now map from other host stamps.
    reanchor(diff_ns, host_rx_ns);
    reanchors_.fetch_add(1, std::memory_order_relaxed);
    return t_ns;
  }
  if (std::llabs(diff_ns - offset_ns) > kJumpNs) {
    // The IMU's clock stepped: take the step out of this and every later stamp (to the minimum-delay estimate,
    // so the corrected time is as if this sample had the window's smallest delay).
    correction_ns_ -= diff_ns - offset_ns;
    jumps_.fetch_add(1, std::memory_order_relaxed);
    return sensor_t_ns + correction_ns_;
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
  return t_ns;
}

}  // namespace liwo::daemon
