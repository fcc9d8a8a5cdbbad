#include "liwo/tools/recorder.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <limits>
#include <set>
#include <stdexcept>
#include <system_error>

#include "liwo/drivers/candump.hpp"

namespace liwo::record {

namespace fs = std::filesystem;

namespace {

constexpr size_t kRecordOverhead = 16 + 14 + 20 + 8;  // pcap record header + Ethernet + IPv4 + UDP
constexpr uint64_t kPcapHeaderBytes = 24;
// A datagram stamped this long before a round of reads that drained every socket cannot still be in flight
// between the kernel's stamp and its socket queue: the held datagrams up to there are written in time order.
constexpr int64_t kReorderMarginNs = 5'000'000;
constexpr int kMaxBatchesPerRound = 64;  // per socket, so one flooded port cannot starve the others
constexpr int kMaxCanFramesPerRound = 4096;

int64_t clockNs(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string errnoText(int e) {
  return fmt::format("{} (errno {})", std::strerror(e), e);
}

bool isEmptyDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec) && fs::is_empty(p, ec);
}

// fsync of a file or folder by path (any descriptor of the inode flushes its data on Linux).
bool syncPath(const fs::path& p, bool directory, std::string& why) {
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC | (directory ? O_DIRECTORY : 0));
  if (fd < 0) {
    why = fmt::format("{}: open for fsync: {}", p.string(), errnoText(errno));
    return false;
  }
  const bool ok = ::fsync(fd) == 0;
  if (!ok) why = fmt::format("{}: fsync: {}", p.string(), errnoText(errno));
  ::close(fd);
  return ok;
}

}  // namespace

fs::path partFolder(const fs::path& dir, int part) {
  if (part <= 1) return dir;
  fs::path d = dir;
  if (!d.has_filename()) d = d.parent_path();  // "rec/" -> "rec"
  return fs::path(d.string() + fmt::format(".{:04d}", part));
}

Recorder::Recorder(RecorderOptions options) : opt_(std::move(options)) {
  if (opt_.dir.empty()) throw std::invalid_argument("no recording folder given");
  if (opt_.udp_ports.empty() && opt_.can_iface.empty())
    throw std::invalid_argument("nothing to record: give at least one UDP port or a CAN interface");
  if (!pcap::parseIpv4(opt_.bind_address, bind_ip_))
    throw std::invalid_argument("bind address '" + opt_.bind_address + "' is not a numeric IPv4 address");
  if (opt_.flush_ms <= 0) throw std::invalid_argument("flush interval must be > 0 ms");
  std::set<uint16_t> seen;
  for (uint16_t p : opt_.udp_ports) {
    if (p == 0) throw std::invalid_argument("UDP port 0 is not a port to record");
    if (!seen.insert(p).second) throw std::invalid_argument(fmt::format("UDP port {} given twice", p));
  }
  if (fs::exists(opt_.dir) && !isEmptyDir(opt_.dir))
    throw std::runtime_error(opt_.dir.string() + ": exists and is not an empty folder (refusing to overwrite)");
  if (!opt_.manifest_template.empty()) {
    const fs::path tpl = fs::is_directory(opt_.manifest_template) ? opt_.manifest_template / "manifest.yaml"
                                                                  : opt_.manifest_template;
    manifest_ = loadManifest(tpl);
    have_manifest_ = true;
    if (!manifest_.wheel.dbc.empty()) {
      dbc_source_ = resolveInRecording(tpl, manifest_.wheel.dbc);
      if (!fs::is_regular_file(dbc_source_))
        throw std::runtime_error(
            fmt::format("{}: the DBC it names does not exist: {}", tpl.string(), dbc_source_.string()));
    }
    if (!opt_.can_iface.empty()) manifest_.wheel.iface = opt_.can_iface;  // the name the candump lines carry
  }
  for (uint16_t p : opt_.udp_ports) {
    UdpReceiverConfig c;
    c.bind_address = opt_.bind_address;
    c.port = p;
    c.rcvbuf_bytes = 8 << 20;
    c.max_datagram_bytes = 65507;  // the largest UDP payload over IPv4: record whatever arrives
    c.min_datagram_bytes = 0;
    c.batch = 32;
    rx_.push_back(std::make_unique<UdpReceiver>(c));
  }
  if (!opt_.can_iface.empty()) {
    SocketCanConfig c;
    c.iface = opt_.can_iface;
    c.fd = true;
    c.error_frames = true;
    c.rcvbuf_bytes = 4 << 20;  // a burst while the disk stalls must wait in the kernel, not be dropped
    can_ = std::make_unique<SocketCan>(c);
  }
  watermark_ns_ = clockNs(CLOCK_REALTIME);
  if (!openPart()) {
    if (wheels_fd_ >= 0) ::close(wheels_fd_);  // no destructor runs after a throwing constructor
    throw std::runtime_error(error_);
  }
}

Recorder::~Recorder() {
  finish();
}

bool Recorder::fail(const std::string& what) {
  if (error_.empty()) error_ = what;
  return false;
}

bool Recorder::openPart() {
  const int part = static_cast<int>(folders_.size()) + 1;
  const fs::path folder = partFolder(opt_.dir, part);
  std::error_code ec;
  if (fs::exists(folder, ec) && !isEmptyDir(folder))
    return fail(folder.string() + ": exists and is not an empty folder (refusing to overwrite)");
  fs::create_directories(folder, ec);
  if (ec) return fail(fmt::format("{}: cannot create folder: {}", folder.string(), ec.message()));
  folders_.push_back(folder);
  stats_.parts = part;
  if (!pcap_.open((folder / "lidar_imu.pcap").string(), 16 << 20)) return fail(pcap_.error());
  pcap_bytes_ = kPcapHeaderBytes;
  wheels_fd_ = ::open((folder / "wheels.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (wheels_fd_ < 0)
    return fail(fmt::format("{}: cannot create: {}", (folder / "wheels.log").string(), errnoText(errno)));
  wheels_bytes_ = 0;
  if (have_manifest_) {  // written first, so a crashed recording is still a readable folder
    RecordingManifest m = manifest_;
    m.lidar_imu_pcap = "lidar_imu.pcap";
    m.wheels_log = "wheels.log";
    m.ground_truth.clear();
    std::string ports;
    for (uint16_t p : opt_.udp_ports) ports += (ports.empty() ? "" : ",") + std::to_string(p);
    m.generator = fmt::format("liwo-record udp={} can={} part={}", ports.empty() ? "-" : ports,
                              opt_.can_iface.empty() ? "-" : opt_.can_iface, part);
    try {
      if (!dbc_source_.empty()) {
        m.wheel.dbc = dbc_source_.filename().string();
        fs::copy_file(dbc_source_, folder / m.wheel.dbc, fs::copy_options::overwrite_existing);
      }
      saveManifest(folder / "manifest.yaml", m);
    } catch (const std::exception& e) {
      return fail(fmt::format("{}: cannot write the manifest: {}", folder.string(), e.what()));
    }
  }
  return true;
}

bool Recorder::closePart() {
  if (folders_.empty() || wheels_fd_ < 0) return error_.empty();
  const fs::path folder = folders_.back();
  bool ok = flush();
  std::string why;
  if (ok && !syncPath(folder / "lidar_imu.pcap", false, why)) ok = fail(why);
  pcap_.close();
  if (ok && ::fsync(wheels_fd_) != 0)
    ok = fail(fmt::format("{}: fsync: {}", (folder / "wheels.log").string(), errnoText(errno)));
  if (::close(wheels_fd_) != 0 && ok)
    ok = fail(fmt::format("{}: close: {}", (folder / "wheels.log").string(), errnoText(errno)));
  wheels_fd_ = -1;
  if (ok && !syncPath(folder, true, why)) ok = fail(why);
  return ok;
}

bool Recorder::flush() {
  if (!pcap_.isOpen() || wheels_fd_ < 0) return fail("recording files are not open");
  if (!pcap_.flush()) {
    const int e = errno;  // what the failed write(2) left
    return fail(fmt::format("{}: {} (errno {})", (folders_.back() / "lidar_imu.pcap").string(), pcap_.error(), e));
  }
  size_t done = 0;
  while (done < wheels_pending_.size()) {
    const ssize_t n = ::write(wheels_fd_, wheels_pending_.data() + done, wheels_pending_.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = n < 0 ? errno : ENOSPC;
      wheels_pending_.erase(0, done);
      return fail(fmt::format("{}: write failed: {}", (folders_.back() / "wheels.log").string(), errnoText(e)));
    }
    done += static_cast<size_t>(n);
  }
  wheels_pending_.clear();
  ++stats_.flushes;
  return true;
}

bool Recorder::writeDatagram(const Held& h) {
  const uint64_t rec = kRecordOverhead + h.payload.size();
  if (opt_.max_file_bytes > 0 && pcap_bytes_ > kPcapHeaderBytes && pcap_bytes_ + rec > opt_.max_file_bytes)
    if (!closePart() || !openPart()) return false;
  if (!pcap_.write(h.t_ns, h.src, h.dst, h.payload))
    return fail(fmt::format("{}: {}", (folders_.back() / "lidar_imu.pcap").string(), pcap_.error()));
  pcap_bytes_ += rec;
  ++stats_.datagrams_written;
  return true;
}

bool Recorder::writeCanLine(const std::string& line) {
  if (opt_.max_file_bytes > 0 && wheels_bytes_ > 0 && wheels_bytes_ + line.size() > opt_.max_file_bytes)
    if (!closePart() || !openPart()) return false;
  wheels_pending_ += line;
  wheels_bytes_ += line.size();
  return true;
}

void Recorder::drainUdp(bool& complete) {
  complete = true;
  for (size_t i = 0; i < rx_.size(); ++i) {
    UdpReceiver& rx = *rx_[i];
    int batches = 0;
    for (; batches < kMaxBatchesPerRound; ++batches) {
      const auto got = rx.receive(0);
      if (got.empty()) break;
      for (const UdpDatagram& d : got) {
        if (d.source.ss_family != AF_INET) {  // cannot be written as IPv4
          rx.countMalformed();
          continue;
        }
        sockaddr_in sin{};
        std::memcpy(&sin, &d.source, sizeof sin);
        Held h;
        h.t_ns = d.kernel_t_ns != 0 ? d.kernel_t_ns : clockNs(CLOCK_REALTIME);  // counted as no_timestamp
        h.src = {ntohl(sin.sin_addr.s_addr), ntohs(sin.sin_port)};
        h.dst = {bind_ip_, opt_.udp_ports[i]};
        h.payload.assign(d.bytes.begin(), d.bytes.end());
        held_.push_back(std::move(h));
      }
    }
    if (batches == kMaxBatchesPerRound) complete = false;
  }
}

void Recorder::drainCan() {
  CanFrame f;
  for (int i = 0; i < kMaxCanFramesPerRound; ++i) {
    const CanReadStatus st = can_->read(f, 0);
    if (st == CanReadStatus::ErrorFrame) {
      ++stats_.can_error_frames;
    } else if (st == CanReadStatus::Frame) {
      ++stats_.can_frames;
      if (f.t_ns == 0) f.t_ns = clockNs(CLOCK_REALTIME);  // counted as missing_timestamps by SocketCan
      if (!writeCanLine(formatCandumpLine(f, opt_.can_iface) + "\n")) return;
    } else {
      return;  // Timeout, Disconnected (reopened later) or Error (counted in the SocketCan stats)
    }
  }
}

bool Recorder::release(int64_t up_to_ns) {
  if (held_.empty()) return true;
  std::stable_sort(held_.begin(), held_.end(), [](const Held& a, const Held& b) { return a.t_ns < b.t_ns; });
  size_t n = 0;
  while (n < held_.size() && held_[n].t_ns <= up_to_ns) {
    if (!writeDatagram(held_[n])) {
      held_.erase(held_.begin(), held_.begin() + static_cast<std::ptrdiff_t>(n));
      return false;
    }
    ++n;
  }
  held_.erase(held_.begin(), held_.begin() + static_cast<std::ptrdiff_t>(n));
  return true;
}

bool Recorder::run(int stop_fd) {
  if (finished_) return fail("recording already finished");
  const int64_t flush_ns = int64_t{opt_.flush_ms} * 1'000'000;
  int64_t next_flush_ns = clockNs(CLOCK_MONOTONIC) + flush_ns;
  std::vector<pollfd> fds;
  while (true) {
    fds.clear();
    fds.push_back({stop_fd, POLLIN, 0});
    for (const auto& rx : rx_) fds.push_back({rx->fd(), POLLIN, 0});
    if (can_ && can_->fd() >= 0) fds.push_back({can_->fd(), POLLIN, 0});
    const int64_t wait_ns = std::max<int64_t>(0, next_flush_ns - clockNs(CLOCK_MONOTONIC));
    int timeout_ms = static_cast<int>((wait_ns + 999'999) / 1'000'000);
    if (can_ && can_->fd() < 0) timeout_ms = std::min(timeout_ms, 100);  // retry a lost interface
    const int ready = ::poll(fds.data(), fds.size(), timeout_ms);
    if (ready < 0 && errno != EINTR) return fail("poll: " + errnoText(errno));
    if (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) return true;
    const int64_t round_ns = clockNs(CLOCK_REALTIME);
    bool complete = true;
    drainUdp(complete);
    if (complete) watermark_ns_ = round_ns - kReorderMarginNs;
    if (can_) drainCan();
    if (!error_.empty() || !release(watermark_ns_)) return false;
    if (clockNs(CLOCK_MONOTONIC) >= next_flush_ns) {
      if (!flush()) return false;
      next_flush_ns = clockNs(CLOCK_MONOTONIC) + flush_ns;
    }
  }
}

bool Recorder::finish() {
  if (finished_) return error_.empty();
  finished_ = true;
  bool complete = true;
  if (error_.empty()) drainUdp(complete);  // what arrived since the last round
  if (can_ && error_.empty()) drainCan();
  const bool released = error_.empty() && release(std::numeric_limits<int64_t>::max());
  const bool closed = closePart();
  return released && closed && error_.empty();
}

const RecorderStats& Recorder::stats() {
  stats_.ports.clear();
  for (size_t i = 0; i < rx_.size(); ++i) stats_.ports.push_back({opt_.udp_ports[i], rx_[i]->stats()});
  stats_.can_iface = opt_.can_iface;
  if (can_) stats_.can = can_->stats();
  return stats_;
}

std::string statsText(const RecorderStats& s) {
  std::string out;
  for (const auto& p : s.ports)
    out += fmt::format(
        "udp port {}: {} datagrams ({} bytes), kernel drops {}, oversized {}, malformed {}, no timestamp {}, "
        "errors {}\n",
        p.port, p.rx.datagrams, p.rx.bytes, p.rx.kernel_drops, p.rx.oversized, p.rx.malformed, p.rx.no_timestamp,
        p.rx.errors);
  if (!s.can_iface.empty())
    out += fmt::format(
        "can {}: {} frames logged, kernel drops {}, {} error frames (bus-off {}), read errors {}, truncated {}, "
        "missing timestamps {}, disconnects {}, reconnects {}\n",
        s.can_iface, s.can_frames, s.can.rx_dropped, s.can_error_frames, s.can.bus_off, s.can.read_errors,
        s.can.truncated, s.can.missing_timestamps, s.can.disconnects, s.can.reconnects);
  out += fmt::format("written: {} datagrams, {} CAN frames in {} folder(s), {} flushes\n", s.datagrams_written,
                     s.can_frames, s.parts, s.flushes);
  return out;
}

}  // namespace liwo::record
