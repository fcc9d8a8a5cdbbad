// SensorClock: each IMU datagram gives diff = sensor time - host receive time = offset - transport delay. The
// largest diff of the window is the sample with the least delay, the best estimate of the offset (the minimal
// delay itself cannot be observed and is absorbed: host stamps map to "sensor time as if sent just now").
// With a skew the diffs of the window are compared at one host time, each carried there along the skew.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <liwo/daemon/receivers.hpp>

namespace liwo::daemon {
namespace {

int64_t along(double skew, int64_t dh_ns) {
  return skew == 0.0 ? 0 : static_cast<int64_t>(std::llround(skew * static_cast<double>(dh_ns)));
}

}  // namespace

// All seq_cst: one total order, so a slot's fields are written before the generation names it and read before
// the reader checks that the writer has not come round to that slot again (TSan models this; fences it cannot).
void SensorClock::publish(const Map& m) {
  const uint64_t g = generation_.load() + 1;
  Slot& s = slots_[g % kSlots];
  s.ref_ns.store(m.ref_ns);
  s.offset_ns.store(m.offset_ns);
  s.skew.store(m.skew);
  generation_.store(g);
}

SensorClock::Map SensorClock::read() const {
  for (;;) {
    const uint64_t g = generation_.load();
    const Slot& s = slots_[g % kSlots];
    const Map m{s.ref_ns.load(), s.offset_ns.load(), s.skew.load()};
    // The writer starts on slot g again only at generation g + kSlots - 1 (its kSlots-th publish from here).
    if (generation_.load() - g < kSlots - 1) return m;
  }
}

int64_t SensorClock::toSensor(int64_t host_ns) const {
  const Map m = read();
  return host_ns + m.offset_ns + along(m.skew, host_ns - m.ref_ns);
}

int64_t SensorClock::bestDiffAt(int64_t h) const {
  int64_t best = std::numeric_limits<int64_t>::min();
  for (int i = 0; i < kBuckets; ++i)
    if (used_[i]) best = std::max(best, best_ns_[i] + along(skew_now_, h - best_host_ns_[i]));
  return best;
}

void SensorClock::reanchor(int64_t diff_ns, int64_t host_rx_ns) {
  used_.fill(false);
  current_ = 0;
  best_ns_[0] = diff_ns;
  best_host_ns_[0] = first_host_ns_[0] = host_rx_ns;
  used_[0] = true;
  bucket_start_ns_ = host_rx_ns;
  publish({host_rx_ns, diff_ns, skew_now_});  // the skew is the clocks' property: kept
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
  if (host_stepped || host_rx_ns < bucket_start_ns_ - kJumpNs) {
    // The host clock moved under a steady sensor: the same sensor times now map from other host stamps.
    reanchor(diff_ns, host_rx_ns);
    reanchors_.fetch_add(1, std::memory_order_relaxed);
    return t_ns;
  }
  const int64_t predicted_ns = bestDiffAt(host_rx_ns);
  if (std::llabs(diff_ns - predicted_ns) > kJumpNs) {
    // The IMU's clock stepped: take the step out of this and every later stamp (to the minimum-delay estimate,
    // so the corrected time is as if this sample had the window's smallest delay).
    correction_ns_ -= diff_ns - predicted_ns;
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
  const auto c = static_cast<std::size_t>(current_);
  if (!used_[c]) first_host_ns_[c] = host_rx_ns;
  if (!used_[c] || diff_ns > best_ns_[c] + along(skew_now_, host_rx_ns - best_host_ns_[c])) {
    best_ns_[c] = diff_ns;
    best_host_ns_[c] = host_rx_ns;
  }
  used_[c] = true;
  // Skew between the oldest bucket's best sample and the newest's. A bucket open for less than half its length
  // may hold a single delayed sample: until its samples span half a bucket, the one before it stands in (a
  // delay spike must not read as a skew).
  const int newest =
      host_rx_ns - first_host_ns_[c] >= kBucketNs / 2 ? current_ : (current_ + kBuckets - 1) % kBuckets;
  const int older = newest == current_ ? kBuckets - 1 : kBuckets - 2;  // buckets before the newest
  for (int k = 1; k <= older && used_[static_cast<std::size_t>(newest)]; ++k) {
    const int o = (current_ + k) % kBuckets;  // oldest first
    if (!used_[static_cast<std::size_t>(o)]) continue;
    const auto n = static_cast<std::size_t>(newest), old = static_cast<std::size_t>(o);
    const int64_t dh_ns = best_host_ns_[n] - best_host_ns_[old];
    if (dh_ns >= kSkewBaselineNs) {
      const double slope = static_cast<double>(best_ns_[n] - best_ns_[old]) / static_cast<double>(dh_ns);
      skew_now_ = std::abs(slope) >= kMinSkew ? slope : 0.0;
    }
    break;
  }
  const int64_t best_ns = bestDiffAt(host_rx_ns);
  const Map m = read();
  if (best_ns != m.offset_ns || skew_now_ != m.skew || (skew_now_ != 0.0 && m.ref_ns != host_rx_ns))
    publish({host_rx_ns, best_ns, skew_now_});
  return t_ns;
}

}  // namespace liwo::daemon
