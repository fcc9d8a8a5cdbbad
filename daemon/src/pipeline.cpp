// Pipeline threads. The estimator loop is the heartbeat of the daemon: it feeds the systemd watchdog, sends
// READY=1 once the sensors are seen and makes the status report, so all of that stops if it gets stuck.
#include <spdlog/spdlog.h>

#include <liwo/daemon/pipeline.hpp>
#include <liwo/daemon/threads.hpp>

namespace liwo::daemon {

void SweepInlet::commit(SweepSlot* slot) {
  slot->assembled_ns = monotonicNs();
  if (slot->received_ns == 0) slot->received_ns = slot->assembled_ns;
  Counters::bump(counters_.sweeps_received);
  channel_.commit(slot);
}

template <class T>
bool SampleInlet<T>::push(const T& sample) {
  Counters::bump(received_);
  if (q_.push(sample)) return true;
  // Sized for seconds of data: being full means the estimator is stuck. Loud, but not once per sample.
  const uint64_t n = overflows_.fetch_add(1, std::memory_order_relaxed) + 1;
  if (n == 1 || n % 1000 == 0)
    spdlog::error("{} queue full: {} samples lost so far (estimator stalled?)", name_, n);
  return false;
}
template class SampleInlet<ImuSample>;
template class SampleInlet<WheelSample>;

Pipeline::Pipeline(const Config& cfg, PipelineSlots slots, Notifier& notifier, PipelineOptions opt)
    : cfg_(cfg),
      slots_(std::move(slots)),
      notifier_(notifier),
      opt_(opt),
      sweeps_(opt.sweep_capacity, static_cast<size_t>(cfg.lidar.slices), opt.sweep_points_reserve,
              counters_.sweeps_dropped),
      imu_q_(opt.imu_capacity),
      wheel_q_(opt.wheel_capacity),
      inlets_{SweepInlet(sweeps_, counters_),
              SampleInlet<ImuSample>(imu_q_, counters_.imu_received, counters_.imu_overflows,
                                     counters_.imu_rejected, "IMU"),
              SampleInlet<WheelSample>(wheel_q_, counters_.wheel_received, counters_.wheel_overflows,
                                       counters_.wheel_rejected, "wheel")} {}

Pipeline::~Pipeline() {
  stop();
  if (latency_csv_ != nullptr) std::fclose(latency_csv_);
}

std::vector<std::string> Pipeline::missingSlots() const {
  std::vector<std::string> missing;
  if (!slots_.lidar) missing.emplace_back("lidar receiver");
  if (cfg_.mode != Mode::kLidar && !slots_.imu) missing.emplace_back("imu receiver");
  if (cfg_.mode == Mode::kLiwo && !slots_.wheel) missing.emplace_back("wheel (CAN) receiver");
  if (!slots_.estimator) missing.emplace_back("estimator");
  if (!slots_.publish) missing.emplace_back("publisher");
  return missing;
}

bool Pipeline::start() {
  if (!missingSlots().empty() || !threads_.empty()) return false;
  if (!cfg_.logging.latency_csv.empty()) {
    latency_csv_ = std::fopen(cfg_.logging.latency_csv.c_str(), "w");
    if (latency_csv_ == nullptr)
      spdlog::error("cannot write latency CSV {}", cfg_.logging.latency_csv.string());
    else
      std::fputs("seq,received_ns,dequeued_ns,estimated_ns,published_ns,latency_ms\n", latency_csv_);
  }
  const auto launch = [this](const char* name, auto body) {
    threads_.emplace_back([this, name, body](std::stop_token st) {
      if (const std::string err = applyThreadPolicy(name, cfg_.threads.of(name)); !err.empty())
        spdlog::error("thread {}: {}", name, err);
      body(st);
    });
  };
  launch("estimator", [this](std::stop_token st) { estimatorLoop(st); });
  launch("lidar_rx", [this](std::stop_token st) { slots_.lidar(st, inlets_.lidar); });
  if (cfg_.mode != Mode::kLidar) launch("imu_rx", [this](std::stop_token st) { slots_.imu(st, inlets_.imu); });
  if (cfg_.mode == Mode::kLiwo) launch("can_rx", [this](std::stop_token st) { slots_.wheel(st, inlets_.wheel); });
  return true;
}

void Pipeline::stop() {
  for (auto& t : threads_) t.request_stop();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
  threads_.clear();
}

bool Pipeline::sensorsSeen() const {
  const CountersSnapshot c = counters_.snapshot();
  if (c.sweeps_received == 0) return false;
  if (cfg_.mode != Mode::kLidar && c.imu_received == 0) return false;
  if (cfg_.mode == Mode::kLiwo && c.wheel_received == 0) return false;
  return true;
}

void Pipeline::estimatorLoop(std::stop_token st) {
  Watchdog watchdog(notifier_.watchdogIntervalNs());
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  imu.reserve(opt_.imu_capacity);
  wheel.reserve(opt_.wheel_capacity);
  prev_ = counters_.snapshot();
  int64_t last_report_ns = monotonicNs();
  const int64_t deadline_ns = static_cast<int64_t>(cfg_.deadline_ms) * 1'000'000;

  while (!st.stop_requested()) {
    SweepSlot* slot = sweeps_.take(std::chrono::microseconds(opt_.wait_timeout_ns / 1000));
    const int64_t now_ns = monotonicNs();
    if (watchdog.due(now_ns)) notifier_.watchdog();

    // Take what the inertial and wheel receivers produced; the local buffers hold at most one queue's worth.
    ImuSample a;
    while (imu.size() < imu.capacity() && imu_q_.pop(a)) imu.push_back(a);
    WheelSample w;
    while (wheel.size() < wheel.capacity() && wheel_q_.pop(w)) wheel.push_back(w);
    const bool buffers_half_full = imu.size() * 2 >= imu.capacity() || wheel.size() * 2 >= wheel.capacity();

    if (slot != nullptr || buffers_half_full) {
      StageStamps stamps;
      if (slot != nullptr) stamps = {slot->sweep.seq, slot->received_ns, now_ns, 0, 0};
      const EstimatorOutput out = slots_.estimator({slot ? &slot->sweep : nullptr, imu, wheel});
      stamps.estimated_ns = monotonicNs();
      imu.clear();
      wheel.clear();
      state_ = out.state;
      estimator_message_ = out.message;
      if (out.odometry) {
        if (!slots_.publish(*out.odometry)) Counters::bump(counters_.publish_errors);
        stamps.published_ns = monotonicNs();
      }
      if (slot != nullptr) {
        Counters::bump(counters_.sweeps_processed);
        if (stamps.published_ns != 0) {
          const int64_t latency_ns = stamps.published_ns - stamps.received_ns;
          latency_.add(static_cast<double>(latency_ns) * 1e-6);
          if (latency_ns > deadline_ns) Counters::bump(counters_.deadline_misses);
          if (latency_csv_ != nullptr)
            std::fprintf(latency_csv_, "%llu,%lld,%lld,%lld,%lld,%.3f\n",
                         static_cast<unsigned long long>(stamps.seq), static_cast<long long>(stamps.received_ns),
                         static_cast<long long>(stamps.dequeued_ns), static_cast<long long>(stamps.estimated_ns),
                         static_cast<long long>(stamps.published_ns), static_cast<double>(latency_ns) * 1e-6);
        }
        last_ = stamps;
        sweeps_.recycle(slot);
      }
    }

    if (!ready_.load(std::memory_order_relaxed) && sensorsSeen()) {
      ready_.store(true, std::memory_order_release);
      notifier_.ready();
      spdlog::info("all sensors seen: ready");
    }
    const int64_t t_ns = monotonicNs();
    if (t_ns - last_report_ns >= opt_.report_period_ns) {
      const StatusReport report = makeReport(t_ns, static_cast<double>(t_ns - last_report_ns) * 1e-9);
      last_report_ns = t_ns;
      if (slots_.report) slots_.report(report);
      notifier_.status(statusLine(report));
      if (latency_csv_ != nullptr) std::fflush(latency_csv_);
    }
  }
}

StatusReport Pipeline::makeReport(int64_t /*now_ns*/, double period_s) {
  const CountersSnapshot c = counters_.snapshot();
  const auto rate = [period_s](uint64_t now, uint64_t before) {
    return period_s > 0.0 ? static_cast<double>(now - before) / period_s : 0.0;
  };
  StatusReport r;
  r.stamp_ns = realtimeNs();
  r.mode = cfg_.mode;
  r.sensors.push_back({"lidar", rate(c.sweeps_received, prev_.sweeps_received), c.sweeps_received,
                       c.sweeps_dropped, static_cast<uint32_t>(sweeps_.depth()),
                       static_cast<uint32_t>(sweeps_.capacity())});
  if (cfg_.mode != Mode::kLidar)
    r.sensors.push_back({"imu", rate(c.imu_received, prev_.imu_received), c.imu_received, c.imu_overflows,
                         static_cast<uint32_t>(imu_q_.depth()), static_cast<uint32_t>(imu_q_.capacity())});
  if (cfg_.mode == Mode::kLiwo)
    r.sensors.push_back({"wheel", rate(c.wheel_received, prev_.wheel_received), c.wheel_received,
                         c.wheel_overflows, static_cast<uint32_t>(wheel_q_.depth()),
                         static_cast<uint32_t>(wheel_q_.capacity())});
  r.sweeps_processed = c.sweeps_processed;
  r.sweeps_dropped = c.sweeps_dropped;
  r.deadline_misses = c.deadline_misses;
  r.imu_overflows = c.imu_overflows;
  r.wheel_overflows = c.wheel_overflows;
  r.latency_p50_ms = latency_.percentile(50);
  r.latency_p95_ms = latency_.percentile(95);
  r.latency_p99_ms = latency_.percentile(99);
  r.latency_max_ms = latency_.max();
  latency_.reset();
  r.last = last_;

  // The estimator's own verdict, downgraded when the inputs are not healthy.
  r.state = state_;
  r.message = estimator_message_;
  std::string problems;
  for (const auto& s : r.sensors)
    if (s.rate_hz == 0.0 && ready()) problems += (problems.empty() ? "" : ", ") + ("no " + s.name + " data");
  if (c.imu_overflows > prev_.imu_overflows || c.wheel_overflows > prev_.wheel_overflows)
    problems += std::string(problems.empty() ? "" : ", ") + "input queue overflow";
  if (!problems.empty()) {
    if (r.state == EstimatorState::kTracking) r.state = EstimatorState::kDegraded;
    r.message = r.message.empty() ? problems : r.message + "; " + problems;
  }
  prev_ = c;
  return r;
}

}  // namespace liwo::daemon
