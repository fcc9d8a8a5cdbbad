// liwo-record: captures live sensor traffic into a recording folder (docs/recording.md, "Recording live"): UDP
// datagrams of the given ports into lidar_imu.pcap (kernel receive stamps, the real source address and ports),
// frames of a SocketCAN interface into wheels.log (candump format, kernel stamps), and a manifest copied from a
// template. Rotates into DIR.0002/, DIR.0003/, ... by size; SIGINT/SIGTERM close the files cleanly (fsync); a
// write error stops it with exit status 1.
#include <fmt/format.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "liwo/tools/recorder.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Record live UDP sensor datagrams and CAN frames into a liwo recording folder"};
  liwo::record::RecorderOptions opt;
  std::string out_dir, tpl;
  std::vector<int> ports;
  double max_file_mb = 0.0;
  app.add_option("--out,-o", out_dir, "recording folder to create (must not exist or be empty)")->required();
  app.add_option("--udp", ports, "UDP port to record (repeatable)");
  app.add_option("--bind", opt.bind_address, "IPv4 address the UDP sockets bind to")->capture_default_str();
  app.add_option("--can-iface", opt.can_iface, "SocketCAN interface to record into wheels.log (e.g. vcan0)");
  app.add_option("--template", tpl,
                 "manifest.yaml (or a recording folder) whose sensors, extrinsics and DBC describe this setup; "
                 "written into the recording with the file names filled in. Without it no manifest is written");
  app.add_option("--max-file-mb", max_file_mb,
                 "start a new folder DIR.0002, DIR.0003, ... before a file exceeds this many MB (10^6 bytes); "
                 "0 = never")
      ->capture_default_str();
  app.add_option("--flush-ms", opt.flush_ms, "write buffered data to the files at least this often")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  // Signals are taken synchronously from a signalfd inside the recording loop: no I/O in a signal handler.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  if (sigprocmask(SIG_BLOCK, &stop_signals, nullptr) != 0) {
    fmt::print(stderr, "liwo-record: error: sigprocmask: {}\n", std::strerror(errno));
    return 1;
  }
  const int sfd = signalfd(-1, &stop_signals, SFD_CLOEXEC);
  if (sfd < 0) {
    fmt::print(stderr, "liwo-record: error: signalfd: {}\n", std::strerror(errno));
    return 1;
  }

  try {
    for (int p : ports) {
      if (p < 1 || p > 65535) throw std::invalid_argument(fmt::format("--udp {}: not a port (1..65535)", p));
      opt.udp_ports.push_back(static_cast<uint16_t>(p));
    }
    if (!(max_file_mb >= 0.0) || !std::isfinite(max_file_mb))
      throw std::invalid_argument("--max-file-mb must be >= 0");
    opt.max_file_bytes = static_cast<uint64_t>(max_file_mb * 1e6);
    if (max_file_mb > 0.0 && opt.max_file_bytes < 4096) throw std::invalid_argument("--max-file-mb: below 4 kB");
    opt.dir = out_dir;
    opt.manifest_template = tpl;

    liwo::record::Recorder rec(opt);
    std::string what;
    for (uint16_t p : opt.udp_ports) what += fmt::format(" udp:{}", p);
    if (!opt.can_iface.empty()) what += " can:" + opt.can_iface;
    fmt::print(stderr, "liwo-record: recording{} into {} (flush every {} ms){}\n", what, out_dir, opt.flush_ms,
               tpl.empty() ? "; no --template: no manifest.yaml is written" : "");

    bool ok = rec.run(sfd);
    if (ok) {
      signalfd_siginfo si{};
      if (::read(sfd, &si, sizeof si) == static_cast<ssize_t>(sizeof si))
        fmt::print(stderr, "liwo-record: {}: closing the recording\n", strsignal(static_cast<int>(si.ssi_signo)));
    }
    ok = rec.finish() && ok;
    fmt::print("{}", liwo::record::statsText(rec.stats()));
    for (const auto& f : rec.folders()) fmt::print("folder: {}\n", f.string());
    std::fflush(stdout);
    if (!ok) {
      fmt::print(stderr, "liwo-record: error: {}\n", rec.error());
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    fmt::print(stderr, "liwo-record: error: {}\n", e.what());
    return 1;
  }
}
