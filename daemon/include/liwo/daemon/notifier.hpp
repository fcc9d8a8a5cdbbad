#pragma once
// systemd integration: a thin wrapper over sd_notify (READY=1, STATUS=, WATCHDOG=1, STOPPING=1) and the
// watchdog pacing logic, both usable without systemd (tests inject a sink instead of the notify socket).
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

namespace liwo::daemon {

class Notifier {
 public:
  using Sink = std::function<void(std::string_view)>;
  // Talks to systemd via $NOTIFY_SOCKET (a no-op when unset, e.g. run from a shell); the watchdog interval
  // comes from $WATCHDOG_USEC.
  Notifier();
  // Sends every message to `sink` instead; for tests.
  Notifier(Sink sink, int64_t watchdog_interval_ns);

  void ready() { send("READY=1"); }
  void status(std::string_view text) { send("STATUS=" + std::string(text)); }
  void watchdog() { send("WATCHDOG=1"); }
  void stopping() { send("STOPPING=1"); }
  int64_t watchdogIntervalNs() const { return watchdog_interval_ns_; }

 private:
  void send(const std::string& msg);
  Sink sink_;
  int64_t watchdog_interval_ns_ = 0;
};

// Paces keep-alives: the estimator loop asks due(now) on every iteration and pings when it says so, so the
// pings stop exactly when that loop stops turning (a stuck estimator gets the service restarted).
class Watchdog {
 public:
  explicit Watchdog(int64_t interval_ns) : period_ns_(interval_ns / 2) {}  // ping at twice the required rate
  bool enabled() const { return period_ns_ > 0; }
  bool due(int64_t now_ns) {
    if (!enabled() || (last_ns_ != 0 && now_ns - last_ns_ < period_ns_)) return false;
    last_ns_ = now_ns;
    return true;
  }

 private:
  int64_t period_ns_;
  int64_t last_ns_ = 0;
};

}  // namespace liwo::daemon
