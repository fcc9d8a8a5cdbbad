// sd_notify wrapper. sd_notify() itself is a no-op without $NOTIFY_SOCKET, so liwod runs the same from a shell.
#include <systemd/sd-daemon.h>

#include <liwo/daemon/notifier.hpp>

namespace liwo::daemon {

Notifier::Notifier() {
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_interval_ns_ = static_cast<int64_t>(usec) * 1000;
  sink_ = [](std::string_view msg) { sd_notify(0, std::string(msg).c_str()); };
}

Notifier::Notifier(Sink sink, int64_t watchdog_interval_ns)
    : sink_(std::move(sink)), watchdog_interval_ns_(watchdog_interval_ns) {}

void Notifier::send(const std::string& msg) {
  if (sink_) sink_(msg);
}

}  // namespace liwo::daemon
