// liwo-replay's planner (recording -> packets with deadlines, time rewriting, faults) and sender loop.
#include "liwo/tools/replay.hpp"

#include <fmt/format.h>
#include <sys/prctl.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "liwo/drivers/dbc.hpp"

namespace liwo::replay {
namespace {

int64_t monoNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

timespec toTimespec(int64_t ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  return ts;
}

// Sleeps to slightly before the deadline (absolute, so lateness never accumulates), then spins to it.
void waitUntil(int64_t deadline_ns, int64_t spin_ns, const std::atomic<bool>* stop) {
  const int64_t wake = deadline_ns - spin_ns;
  while (monoNs() < wake) {
    const timespec ts = toTimespec(wake);
    const int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    if (rc == EINTR && stop != nullptr && stop->load()) return;
    if (rc != 0 && rc != EINTR) break;
  }
  while (monoNs() < deadline_ns) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
}

int64_t secondsToNs(double s) {
  return static_cast<int64_t>(std::llround(s * 1e9));
}

}  // namespace

void parseOnly(const std::string& list, Options& opt) {
  bool lidar = false, imu = false, wheel = false;
  std::string item;
  const auto take = [&](const std::string& name) {
    if (name == "lidar")
      lidar = true;
    else if (name == "imu")
      imu = true;
    else if (name == "wheel")
      wheel = true;
    else if (!name.empty())
      throw std::invalid_argument("--only: unknown stream '" + name + "' (lidar, imu, wheel)");
  };
  for (const char c : list) {
    if (c == ',') {
      take(item);
      item.clear();
    } else {
      item += c;
    }
  }
  take(item);
  if (!lidar && !imu && !wheel) throw std::invalid_argument("--only: no stream named (lidar, imu, wheel)");
  opt.send[static_cast<int>(Stream::Lidar)] = lidar;
  opt.send[static_cast<int>(Stream::LidarPosition)] = lidar;
  opt.send[static_cast<int>(Stream::Imu)] = imu;
  opt.send[static_cast<int>(Stream::Wheel)] = wheel;
  opt.send[static_cast<int>(Stream::Other)] = false;
}

Window selectWindow(const RecordingManifest& m, const std::filesystem::path& manifest_path, const Options& opt) {
  Window w;
  const ScheduleSummary full = summarise(m, manifest_path);
  uint64_t total = 0;
  for (const uint64_t c : full.counts) total += c;
  if (total == 0) throw std::runtime_error("the recording holds no datagrams and no CAN frames");
  w.begin_ns = full.first_ns + secondsToNs(opt.start_s);
  w.end_ns = opt.duration_s ? w.begin_ns + secondsToNs(*opt.duration_s) : full.last_ns + 1;
  w.summary = (opt.start_s > 0.0 || opt.duration_s) ? summarise(m, manifest_path, w.begin_ns, w.end_ns) : full;
  uint64_t enabled = 0;
  for (int s = 0; s < kStreamCount; ++s)
    if (opt.send[s]) enabled += w.summary.counts[s];
  if (enabled == 0)
    throw std::runtime_error(fmt::format("nothing to send: no selected stream has data in [{:.3f} s, {:.3f} s)",
                                         opt.start_s, 1e-9 * static_cast<double>(w.end_ns - full.first_ns)));
  // One nominal IMU step after the last event, so the next loop's first sample is strictly later.
  const int64_t step = m.imu.rate_hz > 0 ? secondsToNs(1.0 / m.imu.rate_hz) : 1'000'000;
  w.period_ns = opt.duration_s ? secondsToNs(*opt.duration_s) : w.summary.last_ns - w.begin_ns + step;
  if (w.summary.imu_first_seq >= 0)
    w.imu_seq_period = static_cast<uint32_t>(w.summary.imu_last_seq - w.summary.imu_first_seq + 1);
  return w;
}

Planner::Planner(const Options& opt, const RecordingManifest& m, const std::filesystem::path& manifest_path)
    : opt_(opt),
      manifest_(m),
      manifest_path_(manifest_path),
      imu_rng_(opt.faults.seed * 2 + 1),
      wheel_rng_(opt.faults.seed * 2 + 2) {
  if (!(opt.rate >= 0.1 && opt.rate <= 10.0))
    throw std::invalid_argument(fmt::format("--rate must be in [0.1, 10], got {}", opt.rate));
  if (opt.start_s < 0.0) throw std::invalid_argument("--start must be >= 0");
  if (opt.duration_s && !(*opt.duration_s > 0.0)) throw std::invalid_argument("--duration must be > 0");
  validate(opt.faults);
  for (const int port : {m.lidar.port, m.lidar.position_port, m.imu.port})
    if (port + opt.port_offset < 1 || port + opt.port_offset > 65535)
      throw std::invalid_argument(
          fmt::format("--port-offset {} moves port {} out of 1..65535", opt.port_offset, port));
  const FaultPlan& f = opt.faults;
  if (f.bad_wheel_checksum > 0.0 || f.bad_wheel_counter > 0.0 || f.wheel_counter_jump_s ||
      f.wheel_counter_wrap_s) {
    const DbcDatabase db = loadDbc(resolveInRecording(manifest_path, m.wheel.dbc));
    const DbcMessage* msg = db.message(m.wheel.message);
    if (msg == nullptr)
      throw std::invalid_argument("wheel faults: DBC " + m.wheel.dbc + " has no message " + m.wheel.message);
    wheel_faults_ =
        WheelFaults(f, *msg, m.wheel.signal_left, m.wheel.signal_right, m.wheel.signal_counter,
                    m.wheel.signal_checksum, m.wheel.checksum_kind == "liwo_sum8", m.wheel.kind == "pulse");
    wheel_faults_on_ = true;
  }
  window_ = selectWindow(m, manifest_path, opt);
  if (f.wheel_counter_wrap_s) {
    // The frame sent first at or after the wrap time (in the first loop), as recorded.
    const DbcDatabase db = loadDbc(resolveInRecording(manifest_path, m.wheel.dbc));
    const DbcMessage* msg = db.message(m.wheel.message);  // exists: checked above
    Schedule scan(m, manifest_path);
    Event e;
    bool found = false;
    while (!found && scan.next(e)) {
      if (e.stream != Stream::Wheel || e.t_ns < window_.begin_ns || e.t_ns >= window_.end_ns) continue;
      const double t_s = 1e-9 * static_cast<double>(e.t_ns - window_.begin_ns) / opt.rate;
      if (t_s < *f.wheel_counter_wrap_s || f.wheel_gap.contains(t_s)) continue;
      if (e.frame.error || e.frame.rtr) continue;
      if (msg == nullptr || e.frame.id != msg->id || e.frame.extended != msg->extended) continue;
      wheel_faults_.setWrapAt(e.frame);
      found = true;
    }
    if (!found)
      throw std::invalid_argument(
          fmt::format("--wheel-counter-wrap: no wheel frame is sent at or after {} s", *f.wheel_counter_wrap_s));
  }
}

bool Planner::pullEvent(Event& e) {
  while (true) {
    if (!schedule_) schedule_ = std::make_unique<Schedule>(manifest_, manifest_path_);
    const bool got = schedule_->next(e);
    if (got && e.t_ns < window_.begin_ns) continue;
    if (!got || e.t_ns >= window_.end_ns) {
      if (!opt_.loop) return false;
      ++loop_;
      schedule_.reset();
      continue;
    }
    if (!opt_.enabled(e.stream)) continue;
    return true;
  }
}

void Planner::transform(Packet& p, int64_t t_rec_ns) {
  TimeMap map;
  map.origin_ns = window_.begin_ns;
  uint32_t seq_shift = 0;
  if (!opt_.keep_sensor_time) {
    map.rate = opt_.rate;
    map.shift_ns = loop_ * window_.period_ns;
    seq_shift = static_cast<uint32_t>(static_cast<uint64_t>(loop_) * window_.imu_seq_period);
  }
  const FaultPlan& f = opt_.faults;
  const bool jump_sensor = (f.clock_sensor == ClockSensor::Lidar && p.stream == Stream::Lidar) ||
                           (f.clock_sensor == ClockSensor::Imu && p.stream == Stream::Imu);
  if (jump_sensor && 1e-9 * static_cast<double>(p.deadline_ns) >= f.clock_at_s) {
    map.offset_ns = secondsToNs(f.clock_delta_s);
    ++counts_.clock_jumped;
  }
  if (p.stream == Stream::Lidar && !map.identity()) rewriteVelodyneStamp(p.bytes, t_rec_ns, map);
  if (p.stream == Stream::Imu && (!map.identity() || seq_shift != 0)) rewriteImuDatagram(p.bytes, map, seq_shift);
}

bool Planner::next(Packet& out) {
  const FaultPlan& f = opt_.faults;
  while (ready_.empty()) {
    if (!pullEvent(event_)) {
      if (!held_imu_) return false;
      ready_.push_back(std::move(*held_imu_));  // the last datagram was held back: it still goes out, late
      held_imu_.reset();
      break;
    }
    Packet p;
    const double rel = static_cast<double>(event_.t_ns - window_.begin_ns + loop_ * window_.period_ns);
    p.deadline_ns = static_cast<int64_t>(std::llround(rel / opt_.rate));
    p.stream = event_.stream;
    p.port = p.stream == Stream::Wheel ? 0 : static_cast<uint16_t>((event_.port + opt_.port_offset) & 0xFFFF);
    p.bytes = std::move(event_.bytes);
    p.frame = event_.frame;
    const double t_s = 1e-9 * static_cast<double>(p.deadline_ns);
    switch (p.stream) {
      case Stream::Lidar:
      case Stream::LidarPosition:
        if (f.lidar_gap.contains(t_s)) {
          ++counts_.lidar_gap_dropped;
          continue;
        }
        transform(p, event_.t_ns);
        ready_.push_back(std::move(p));
        break;
      case Stream::Wheel:
        if (f.wheel_gap.contains(t_s)) {
          ++counts_.wheel_gap_dropped;
          continue;
        }
        if (wheel_faults_on_) wheel_faults_.apply(p.frame, t_s, wheel_rng_, counts_);
        ready_.push_back(std::move(p));
        break;
      case Stream::Imu: {
        transform(p, event_.t_ns);
        const double u = imu_rng_.uniform();  // one draw per datagram, whatever happens to it
        // While a datagram is held back, the next one goes out intact so the swap is a clean reorder.
        const ImuFault fault = held_imu_ ? ImuFault::None : imuFaultFor(f, u);
        switch (fault) {
          case ImuFault::Drop:
            ++counts_.imu_dropped;
            continue;
          case ImuFault::Reorder:
            ++counts_.imu_reordered;
            held_imu_ = std::move(p);
            continue;
          case ImuFault::Duplicate:
            ++counts_.imu_duplicated;
            ready_.push_back(p);
            break;
          case ImuFault::Corrupt:
            ++counts_.imu_corrupted;
            corruptImuCrc(p.bytes);
            break;
          case ImuFault::Nan:
            ++counts_.imu_nan;
            putImuNan(p.bytes, static_cast<int>(imu_rng_.next() % 6));
            break;
          case ImuFault::None:
            break;
        }
        const int64_t deadline = p.deadline_ns;
        ready_.push_back(std::move(p));
        if (held_imu_ && fault == ImuFault::None) {
          held_imu_->deadline_ns = deadline;
          ready_.push_back(std::move(*held_imu_));
          held_imu_.reset();
        }
        break;
      }
      case Stream::Other:
        ready_.push_back(std::move(p));
        break;
    }
  }
  out = std::move(ready_.front());
  ready_.pop_front();
  return true;
}

void JitterStats::add(int64_t late_ns) {
  if (count_ == 0 || late_ns > max_ns_) max_ns_ = late_ns;
  if (count_ == 0 || late_ns < min_ns_) min_ns_ = late_ns;
  ++count_;
  if (late_ns < 0) ++early_;
  ++bins_[binOf(late_ns)];
}

size_t JitterStats::binOf(int64_t late_ns) {
  const int64_t t = std::max<int64_t>(late_ns, 0);
  if (t < kFineEndNs) return static_cast<size_t>(t / kFineNs);
  if (t < kCoarseEndNs) return kFine + static_cast<size_t>((t - kFineEndNs) / kCoarseNs);
  return kBins;
}

int64_t JitterStats::binUpperNs(size_t bin) {
  if (bin < kFine) return static_cast<int64_t>(bin + 1) * kFineNs;
  return kFineEndNs + static_cast<int64_t>(bin - kFine + 1) * kCoarseNs;
}

double JitterStats::percentileUs(double q) const {
  if (count_ == 0) return 0.0;
  const auto rank = static_cast<uint64_t>(std::ceil(q * static_cast<double>(count_)));
  uint64_t seen = 0;
  for (size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen >= std::max<uint64_t>(rank, 1)) {
      if (i == kBins) return maxUs();
      return std::min(1e-3 * static_cast<double>(binUpperNs(i)), maxUs());  // the bin's upper edge
    }
  }
  return maxUs();
}

Report run(Planner& planner, const Transport& transport, const Options& opt, const std::atomic<bool>* stop) {
  Report r;
  r.rate = opt.rate;
  prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);  // default 50 us slack would dominate the jitter
  const int64_t start = monoNs() + 20'000'000;   // a little lead so the first packets are not late already
  Packet p;
  while (true) {
    if (stop != nullptr && stop->load()) {
      r.interrupted = true;
      break;
    }
    if (!planner.next(p)) break;
    const int64_t deadline = start + p.deadline_ns;
    waitUntil(deadline, opt.spin_ns, stop);
    if (stop != nullptr && stop->load()) {
      r.interrupted = true;
      break;
    }
    const int64_t now = monoNs();
    bool ok = false;
    if (p.stream == Stream::Wheel)
      ok = transport.can && transport.can(p.frame);
    else
      ok = transport.udp && transport.udp(p.port, p.bytes);
    r.jitter.add(now - deadline);
    StreamCounts& c = r.streams[static_cast<size_t>(p.stream)];
    if (ok) {
      ++c.sent;
      c.bytes += p.stream == Stream::Wheel ? p.frame.len : p.bytes.size();
    } else {
      ++c.send_errors;
    }
  }
  r.wall_s = 1e-9 * static_cast<double>(monoNs() - start);
  r.loops = planner.loopsStarted();
  r.faults = planner.faults();
  return r;
}

std::string formatReport(const Report& r) {
  std::string s;
  uint64_t total = 0;
  for (const auto& c : r.streams) total += c.sent;
  s += fmt::format("liwo-replay: {} packets in {:.2f} s at rate {}{} ({} loop{}, {})\n", total, r.wall_s, r.rate,
                   r.interrupted ? ", interrupted" : "", r.loops, r.loops == 1 ? "" : "s", r.scheduling);
  for (int i = 0; i < kStreamCount; ++i) {
    const StreamCounts& c = r.streams[static_cast<size_t>(i)];
    if (c.sent == 0 && c.send_errors == 0) continue;
    s += fmt::format("  {:<15} {:>9} sent  {:>6} send errors  {:>12} bytes\n", streamName(static_cast<Stream>(i)),
                     c.sent, c.send_errors, c.bytes);
  }
  const JitterStats& j = r.jitter;
  s += fmt::format("  jitter (send - deadline): p50 {:.1f} us, p99 {:.1f} us, max {:.1f} us over {} packets\n",
                   j.percentileUs(0.5), j.percentileUs(0.99), j.maxUs(), j.count());
  const FaultCounts& f = r.faults;
  const uint64_t faults = f.imu_dropped + f.imu_duplicated + f.imu_reordered + f.imu_corrupted + f.imu_nan +
                          f.lidar_gap_dropped + f.wheel_gap_dropped + f.clock_jumped + f.wheel_bad_checksum +
                          f.wheel_counter_jumped + f.wheel_bad_counter + f.wheel_counter_wrapped;
  if (faults > 0)
    s += fmt::format(
        "  faults: imu dropped {}, duplicated {}, reordered {}, bad crc {}, nan {}; lidar gap dropped {}; "
        "wheel gap dropped {}; clock-jumped {}; wheel bad checksum {}, counter-jumped {}, repeated counter {}, "
        "counter wraps {}\n",
        f.imu_dropped, f.imu_duplicated, f.imu_reordered, f.imu_corrupted, f.imu_nan, f.lidar_gap_dropped,
        f.wheel_gap_dropped, f.clock_jumped, f.wheel_bad_checksum, f.wheel_counter_jumped, f.wheel_bad_counter,
        f.wheel_counter_wrapped);
  return s;
}

std::string reportJson(const Report& r) {
  using Json = nlohmann::ordered_json;  // keys in the order written (docs/replay.md)
  Json streams = Json::object();
  for (int i = 0; i < kStreamCount; ++i) {
    const StreamCounts& c = r.streams[static_cast<size_t>(i)];
    streams[std::string(streamName(static_cast<Stream>(i)))] = {
        {"sent", c.sent}, {"send_errors", c.send_errors}, {"bytes", c.bytes}};
  }
  const JitterStats& j = r.jitter;
  const FaultCounts& f = r.faults;
  const Json doc = {
      {"rate", r.rate},
      {"wall_s", r.wall_s},
      {"loops", r.loops},
      {"interrupted", r.interrupted},
      {"scheduling", r.scheduling},
      {"streams", streams},
      {"jitter_us",
       {{"count", j.count()},
        {"p50", j.percentileUs(0.5)},
        {"p99", j.percentileUs(0.99)},
        {"max", j.maxUs()},
        {"min", j.minUs()},
        {"early", j.early()}}},
      {"faults",
       {{"imu_dropped", f.imu_dropped},
        {"imu_duplicated", f.imu_duplicated},
        {"imu_reordered", f.imu_reordered},
        {"imu_corrupted", f.imu_corrupted},
        {"imu_nan", f.imu_nan},
        {"lidar_gap_dropped", f.lidar_gap_dropped},
        {"wheel_gap_dropped", f.wheel_gap_dropped},
        {"clock_jumped", f.clock_jumped},
        {"wheel_bad_checksum", f.wheel_bad_checksum},
        {"wheel_counter_jumped", f.wheel_counter_jumped},
        {"wheel_bad_counter", f.wheel_bad_counter},
        {"wheel_counter_wrapped", f.wheel_counter_wrapped}}},
  };
  // NaN and infinities become null; invalid UTF-8 becomes U+FFFD instead of an exception.
  return doc.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

}  // namespace liwo::replay
