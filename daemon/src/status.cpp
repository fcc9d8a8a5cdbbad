// Status helpers: the STATUS= summary and the latency percentiles of one report period.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <liwo/daemon/status.hpp>

namespace liwo::daemon {

std::string_view estimatorStateName(EstimatorState s) {
  switch (s) {
    case EstimatorState::kInitialising:
      return "initialising";
    case EstimatorState::kTracking:
      return "tracking";
    case EstimatorState::kDegraded:
      return "degraded";
    case EstimatorState::kLost:
      return "lost";
  }
  return "?";
}

std::string statusLine(const StatusReport& r) {
  std::string line = fmt::format("{} ({})", estimatorStateName(r.state), modeName(r.mode));
  for (const auto& s : r.sensors) line += fmt::format(" {} {:.1f} Hz", s.name, s.rate_hz);
  line += fmt::format(", latency p50 {:.1f} p99 {:.1f} ms, drops {}, misses {}", r.latency_p50_ms,
                      r.latency_p99_ms, r.sweeps_dropped, r.deadline_misses);
  if (r.imu_overflows + r.wheel_overflows > 0)
    line += fmt::format(", QUEUE OVERFLOW imu {} wheel {}", r.imu_overflows, r.wheel_overflows);
  if (!r.message.empty()) line += ", " + r.message;
  return line;
}

LatencyWindow::LatencyWindow(size_t capacity) : values_(capacity == 0 ? 1 : capacity, 0.0) {
  scratch_.reserve(values_.size());
}

void LatencyWindow::add(double ms) {
  values_[count_ % values_.size()] = ms;
  ++count_;
  max_ms_ = std::max(max_ms_, ms);
}

double LatencyWindow::percentile(double p) {
  const size_t n = size();
  if (n == 0) return 0.0;
  scratch_.assign(values_.begin(), values_.begin() + static_cast<std::ptrdiff_t>(n));
  // Nearest rank: the smallest value with at least p% of the samples at or below it.
  const double rank = std::ceil(std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(n));
  const size_t k = rank < 1.0 ? 0 : static_cast<size_t>(rank) - 1;
  std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k), scratch_.end());
  return scratch_[k];
}

void LatencyWindow::reset() {
  count_ = 0;
  max_ms_ = 0.0;
}

}  // namespace liwo::daemon
