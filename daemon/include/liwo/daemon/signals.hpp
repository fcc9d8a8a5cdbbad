#pragma once
// Signals handled synchronously: the set is blocked in the main thread before any other thread exists (so
// every thread inherits the mask) and the main thread waits for them with sigtimedwait. No async handler runs,
// so no signal can interrupt the estimator or crash the daemon.
#include <signal.h>

#include <chrono>

namespace liwo::daemon {

class SignalWaiter {
 public:
  // Blocks SIGTERM, SIGINT, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM in the calling thread and ignores
  // SIGPIPE (a dropped socket peer must not kill us).
  SignalWaiter();
  // The signal received, or 0 after `timeout` without one.
  int wait(std::chrono::milliseconds timeout);
  static bool isShutdown(int sig) { return sig == SIGTERM || sig == SIGINT || sig == SIGQUIT; }

 private:
  sigset_t set_;
};

}  // namespace liwo::daemon
