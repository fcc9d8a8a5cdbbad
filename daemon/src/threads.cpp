// Thread naming, SCHED_FIFO and affinity via pthreads; errors are returned as text for the log.
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <liwo/daemon/threads.hpp>

namespace liwo::daemon {

namespace {
int64_t clockNs(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
}  // namespace

int64_t monotonicNs() {
  return clockNs(CLOCK_MONOTONIC);
}
int64_t realtimeNs() {
  return clockNs(CLOCK_REALTIME);
}

std::string applyThreadPolicy(std::string_view name, const ThreadConfig& cfg) {
  const std::string short_name(name.substr(0, 15));  // the kernel keeps 15 characters
  pthread_setname_np(pthread_self(), short_name.c_str());
  std::string problems;
  if (!cfg.cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int cpu : cfg.cpus)
      if (cpu >= 0 && cpu < CPU_SETSIZE) CPU_SET(cpu, &set);
    if (const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set); rc != 0)
      problems += "CPU affinity: " + std::string(std::strerror(rc));
  }
  if (cfg.priority > 0) {
    sched_param sp{};
    sp.sched_priority = cfg.priority;
    if (const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); rc != 0)
      problems += std::string(problems.empty() ? "" : "; ") + "SCHED_FIFO " + std::to_string(cfg.priority) + ": " +
                  std::strerror(rc) + (rc == EPERM ? " (needs CAP_SYS_NICE or an RLIMIT_RTPRIO)" : "");
  }
  return problems;
}

std::string lockMemory() {
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) return {};
  const int err = errno;
  return std::string("mlockall: ") + std::strerror(err) + (err == EPERM ? " (needs CAP_IPC_LOCK)" : "");
}

}  // namespace liwo::daemon
