#pragma once
// Clocks and per-thread real-time settings (SCHED_FIFO priority, CPU affinity) from the config.
#include <cstdint>
#include <liwo/daemon/config.hpp>
#include <string>
#include <string_view>

namespace liwo::daemon {

int64_t monotonicNs();  // CLOCK_MONOTONIC: latency stamps
int64_t realtimeNs();   // CLOCK_REALTIME: message stamps meant for humans

// Names the calling thread and applies its policy. Returns an empty string on success, else what failed
// (e.g. EPERM for SCHED_FIFO without CAP_SYS_NICE); the caller decides whether that is fatal.
std::string applyThreadPolicy(std::string_view name, const ThreadConfig& cfg);

// mlockall(MCL_CURRENT | MCL_FUTURE); empty string on success.
std::string lockMemory();

}  // namespace liwo::daemon
