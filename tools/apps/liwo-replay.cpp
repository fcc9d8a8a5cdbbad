// liwo-replay: plays a recording (docs/recording.md) onto the wire in real time -- UDP datagrams to
// dest:port, wheel CAN frames onto a SocketCAN interface -- at absolute deadlines, and reports its own jitter.
//   liwo-replay --recording DIR [--rate R] [--can-iface IFACE] [--only lidar,imu,wheel] [--print-config]
//               [--loop] [--start S] [--duration S] [--keep-sensor-time] [--dest ADDR] [--report-json F]
//               [fault options, see --help and docs/replay.md]
// Exit codes: 0 done, 1 runtime error (recording, CAN interface, send setup), 2 usage error.
#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <exception>
#include <fstream>
#include <memory>
#include <optional>
#include <string>

#include "liwo/drivers/socketcan.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/replay.hpp"
#include "liwo/tools/replay_config.hpp"
#include "liwo/tools/replay_net.hpp"

namespace {

std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) {
  g_stop.store(true);
}

std::filesystem::path manifestPathOf(const std::filesystem::path& p) {
  return std::filesystem::is_directory(p) ? p / "manifest.yaml" : p;
}

}  // namespace

int main(int argc, char** argv) {
  namespace rp = liwo::replay;
  CLI::App app{"liwo-replay: play a liwo recording onto UDP and SocketCAN in real time"};
  rp::Options opt;
  std::string recording, only, report_json, lidar_gap, wheel_gap, clock_jump;
  bool print_config = false;
  double duration = 0.0, counter_jump = -1.0, counter_wrap = -1.0;
  int priority = 10;  // below liwod's receiver and estimator threads (70..85)
  app.add_option("--recording", recording, "recording folder (or its manifest.yaml)")->required();
  app.add_option("--rate", opt.rate, "playback speed, 0.1..10 (2 = twice as fast)")->capture_default_str();
  app.add_option("--can-iface", opt.can_iface, "SocketCAN interface for the wheel frames")->capture_default_str();
  app.add_option("--only", only, "streams to send, comma-separated: lidar,imu,wheel (default: all)");
  app.add_flag("--print-config", print_config, "print the matching liwod YAML config and exit");
  app.add_flag("--loop", opt.loop, "start over at the end (sensor times keep increasing)");
  app.add_option("--start", opt.start_s, "skip this many seconds of the recording")->capture_default_str();
  app.add_option("--duration", duration, "play this many seconds of the recording (default: to the end)");
  app.add_flag("--keep-sensor-time", opt.keep_sensor_time,
               "never rewrite sensor times (at rate != 1 or across loops)");
  app.add_option("--dest", opt.dest, "UDP destination address (numeric)")->capture_default_str();
  app.add_option("--priority", priority,
                 "SCHED_FIFO priority 1..99 of the sender if allowed (0: normal scheduling)")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
  app.add_option("--port-offset", opt.port_offset, "add this to every UDP destination port")
      ->capture_default_str();
  app.add_option("--report-json", report_json, "also write the report as JSON to this file");
  app.add_option("--seed", opt.faults.seed, "seed of the random faults")->capture_default_str();
  app.add_option("--drop-imu", opt.faults.drop_imu, "fault: drop this fraction of IMU datagrams");
  app.add_option("--dup-imu", opt.faults.dup_imu, "fault: send this fraction of IMU datagrams twice");
  app.add_option("--reorder-imu", opt.faults.reorder_imu, "fault: swap this fraction with the next datagram");
  app.add_option("--corrupt-imu", opt.faults.corrupt_imu, "fault: this fraction gets a wrong CRC");
  app.add_option("--nan-imu", opt.faults.nan_imu, "fault: this fraction gets a NaN (with a correct CRC)");
  app.add_option("--lidar-gap", lidar_gap, "fault: START:DURATION s (replay time) without LiDAR packets");
  app.add_option("--wheel-gap", wheel_gap, "fault: START:DURATION s (replay time) without wheel frames");
  app.add_option("--clock-jump", clock_jump, "fault: SENSOR:AT:DELTA_S, e.g. imu:20:3600 (lidar|imu)");
  app.add_option("--bad-wheel-checksum", opt.faults.bad_wheel_checksum,
                 "fault: this fraction of wheel frames "
                 "gets a wrong checksum");
  app.add_option("--bad-wheel-counter", opt.faults.bad_wheel_counter,
                 "fault: this fraction of wheel frames repeats the previous frame's message counter");
  app.add_option("--wheel-counter-jump", counter_jump, "fault: from AT s on, pulse and message counters jump");
  app.add_option("--wheel-counter-wrap", counter_wrap,
                 "fault: pulse and message counters shifted so that they roll over at AT s");
  CLI11_PARSE(app, argc, argv);

  opt.recording = recording;
  try {
    if (!only.empty()) rp::parseOnly(only, opt);
    if (app.count("--duration") > 0) opt.duration_s = duration;
    if (!lidar_gap.empty()) opt.faults.lidar_gap = rp::parseTimeWindow(lidar_gap, "--lidar-gap");
    if (!wheel_gap.empty()) opt.faults.wheel_gap = rp::parseTimeWindow(wheel_gap, "--wheel-gap");
    if (!clock_jump.empty()) rp::parseClockJump(clock_jump, opt.faults);
    if (app.count("--wheel-counter-jump") > 0) opt.faults.wheel_counter_jump_s = counter_jump;
    if (app.count("--wheel-counter-wrap") > 0) opt.faults.wheel_counter_wrap_s = counter_wrap;
    rp::validate(opt.faults);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "liwo-replay: %s\n", e.what());
    return 2;
  }

  const std::filesystem::path manifest_path = manifestPathOf(opt.recording);
  liwo::RecordingManifest manifest;
  try {
    manifest = liwo::loadManifest(manifest_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "liwo-replay: %s\n", e.what());
    return 1;
  }

  std::unique_ptr<rp::Planner> planner;
  try {
    planner = std::make_unique<rp::Planner>(opt, manifest, manifest_path);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "liwo-replay: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "liwo-replay: %s: %s\n", opt.recording.string().c_str(), e.what());
    return 1;
  }
  const rp::Window& win = planner->window();
  const bool has_wheel = win.summary.counts[static_cast<int>(rp::Stream::Wheel)] > 0;

  if (print_config) {
    rp::PrintConfigOptions pc;
    pc.dest = opt.dest;
    pc.can_iface = opt.can_iface;
    pc.port_offset = opt.port_offset;
    pc.lidar = opt.enabled(rp::Stream::Lidar);
    pc.imu = opt.enabled(rp::Stream::Imu);
    pc.wheel = opt.enabled(rp::Stream::Wheel);
    pc.has_wheel_frames = has_wheel;
    try {
      std::fputs(rp::liwodConfigYaml(manifest, manifest_path, pc).c_str(), stdout);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "liwo-replay: %s\n", e.what());
      return 1;
    }
    return 0;
  }

  if (opt.rate != 1.0 && !opt.keep_sensor_time && opt.enabled(rp::Stream::Imu))
    std::fprintf(stderr,
                 "liwo-replay: note: at --rate %g the sensor times are rewritten, but the IMU's rates and "
                 "accelerations stay as recorded, so they no longer match the stretched motion; for a "
                 "physically consistent replay into liwod add --keep-sensor-time (docs/replay.md)\n",
                 opt.rate);

  // Senders: one unconnected UDP socket for every port, the CAN socket only when wheels are sent.
  rp::Transport transport;
  std::optional<rp::UdpFanout> udp;
  std::optional<liwo::SocketCan> can;
  if (opt.enabled(rp::Stream::Wheel) && has_wheel) {
    try {
      liwo::SocketCanConfig cc;
      cc.iface = opt.can_iface;
      cc.error_frames = false;
      can.emplace(cc);
    } catch (const std::exception& e) {
      std::fprintf(
          stderr,
          "liwo-replay: cannot open CAN interface '%s': %s\n"
          "  create it with: sudo modprobe vcan && sudo ip link add dev %s type vcan && "
          "sudo ip link set %s up\n"
          "  (on a host without CAN: tests/vm/run-in-vm.sh), or replay without wheels: --only lidar,imu\n",
          opt.can_iface.c_str(), e.what(), opt.can_iface.c_str(), opt.can_iface.c_str());
      return 1;
    }
    transport.can = [&can](const liwo::CanFrame& f) { return can->send(f); };
  }
  try {
    udp.emplace(opt.dest);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "liwo-replay: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "liwo-replay: %s\n", e.what());
    return 1;
  }
  transport.udp = [&udp](uint16_t port, std::span<const uint8_t> bytes) { return udp->send(port, bytes); };
  std::string scheduling = "SCHED_OTHER";
  if (priority > 0) {
    const std::string why = rp::setRealtimePriority(priority);
    if (why.empty()) {
      scheduling = "SCHED_FIFO " + std::to_string(priority);
    } else {
      scheduling = "SCHED_OTHER: " + why;
      if (app.count("--priority") > 0)
        std::fprintf(stderr, "liwo-replay: warning: %s; running at normal priority\n", why.c_str());
    }
  }

  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  rp::Report report;
  try {
    report = rp::run(*planner, transport, opt, &g_stop);
    report.scheduling = scheduling;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "liwo-replay: %s\n", e.what());
    return 1;
  }
  std::fputs(rp::formatReport(report).c_str(), stderr);
  if (can) {  // the CAN socket's own view: a link that went down (ENETDOWN) is reopened, ENOBUFS is counted
    const liwo::SocketCanStats& cs = can->stats();
    std::fprintf(stderr, "  can %s: %lld frames sent, %lld send failures, %lld disconnects, %lld reconnects%s%s\n",
                 opt.can_iface.c_str(), static_cast<long long>(cs.frames_tx),
                 static_cast<long long>(cs.send_failures), static_cast<long long>(cs.disconnects),
                 static_cast<long long>(cs.reconnects), cs.send_failures > 0 ? "; last error: " : "",
                 cs.send_failures > 0 ? can->lastError().c_str() : "");
  }
  if (!report_json.empty()) {
    std::ofstream out(report_json);
    out << rp::reportJson(report);
    if (!out) {
      std::fprintf(stderr, "liwo-replay: cannot write %s\n", report_json.c_str());
      return 1;
    }
  }
  return 0;
}
