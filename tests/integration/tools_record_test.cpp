// liwo-record as a subprocess on loopback: every datagram of two ports in the pcap, byte-identical, with the real
// source address and ports and increasing kernel stamps; SIGTERM closes cleanly; a SIGKILLed recording reads back
// up to its last flush (and a record cut mid-write is reported as truncated); rotation into DIR.0002/...; a write
// error (file size limit) stops it with the errno text and exit status 1; bad arguments are refused.
#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <pcap/pcap.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/udp_receiver.hpp"
#include "liwo/tools/recorder.hpp"
#include "liwo/tools/recording.hpp"
#include "test_data.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A payload that names its stream and index, of a varying length.
std::vector<uint8_t> payload(int stream, int i, size_t size = 0) {
  if (size == 0) size = 8 + static_cast<size_t>((i * 37) % 1200);
  std::vector<uint8_t> p(size);
  for (size_t k = 0; k < size; ++k) p[k] = static_cast<uint8_t>(stream * 31 + i * 7 + k * 13);
  p[0] = static_cast<uint8_t>(stream);
  p[1] = static_cast<uint8_t>(i & 0xFF);
  return p;
}

uint16_t localPort(int fd) {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  return ntohs(a.sin_port);
}

struct Got {
  int64_t t_ns = 0;
  uint32_t src_ip = 0;
  uint16_t src_port = 0, dst_port = 0;
  std::vector<uint8_t> payload;
};

// Every datagram of a pcap; *end says how reading stopped (End or Error), *error the reader's message.
std::vector<Got> readPcap(const fs::path& p, pcap::ReadStatus* end = nullptr, std::string* error = nullptr) {
  std::vector<Got> out;
  pcap::PcapReader r;
  if (!r.open(p.string())) {
    if (end != nullptr) *end = pcap::ReadStatus::Error;
    if (error != nullptr) *error = r.error();
    return out;
  }
  pcap::UdpDatagram d;
  pcap::ReadStatus st;
  while ((st = r.next(d)) == pcap::ReadStatus::Datagram)
    out.push_back({d.t_ns, d.src_ip, d.src_port, d.dst_port, {d.payload.begin(), d.payload.end()}});
  if (end != nullptr) *end = st;
  if (error != nullptr) *error = r.error();
  return out;
}

class RecordProgram : public ::testing::Test {
 protected:
  void SetUp() override {
    bin_ = fs::path(LIWO_BINARY_DIR) / "tools" / "liwo-record";
    ASSERT_TRUE(fs::exists(bin_)) << bin_ << " not built (build the liwo-record target)";
    work_ = fs::temp_directory_path() / ("liwo_record_" + std::to_string(::getpid()));
    fs::remove_all(work_);
    fs::create_directories(work_);
    rec_ = work_ / "rec";
  }
  void TearDown() override {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    fs::remove_all(work_);
  }

  // Two ports per test case from the pid, so parallel ctest processes do not collide.
  uint16_t port(int k) const {
    const int idx = ::testing::UnitTest::GetInstance()->current_test_info()->line() % 64;
    return static_cast<uint16_t>(20000 + (::getpid() * 131 + idx * 2 + k) % 40000);
  }

  // Starts liwo-record with args; fsize_limit > 0 sets RLIMIT_FSIZE (SIGXFSZ ignored: writes fail with EFBIG).
  void start(const std::vector<std::string>& args, rlim_t fsize_limit = 0) {
    pid_ = ::fork();
    ASSERT_GE(pid_, 0);
    if (pid_ == 0) {
      const int o = ::open((work_ / "out.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open((work_ / "err.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(o, 1);
      ::dup2(e, 2);
      if (fsize_limit > 0) {
        ::signal(SIGXFSZ, SIG_IGN);
        const rlimit rl{fsize_limit, fsize_limit};
        ::setrlimit(RLIMIT_FSIZE, &rl);
      }
      std::vector<std::string> all{bin_.string()};
      all.insert(all.end(), args.begin(), args.end());
      std::vector<char*> argv;
      for (auto& a : all) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
  }
  // Waits until the first pcap exists (the sockets are bound before it is created).
  bool waitReady() {
    for (int i = 0; i < 500; ++i) {
      if (fs::exists(rec_ / "lidar_imu.pcap")) return true;
      if (::waitpid(pid_, &status_, WNOHANG) == pid_) {
        pid_ = -1;
        return false;
      }
      std::this_thread::sleep_for(10ms);
    }
    return false;
  }
  // The exit status (128 + signal if killed), -1 on timeout.
  int waitExit(int timeout_ms = 10000) {
    for (int waited = 0; waited < timeout_ms; waited += 10) {
      if (pid_ <= 0) return WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_);
      if (::waitpid(pid_, &status_, WNOHANG) == pid_) {
        pid_ = -1;
        continue;
      }
      std::this_thread::sleep_for(10ms);
    }
    return -1;
  }
  std::string out() const { return slurp(work_ / "out.txt"); }
  std::string err() const { return slurp(work_ / "err.txt"); }

  fs::path bin_, work_, rec_;
  pid_t pid_ = -1;
  int status_ = 0;
};

// A manifest template whose ports are the recorded ones; its DBC sits next to it.
fs::path writeTemplate(const fs::path& dir, uint16_t lidar_port, uint16_t imu_port) {
  fs::create_directories(dir);
  fs::copy_file(test::sourceDir() / "config/dbc/liwo_wheel.dbc", dir / "liwo_wheel.dbc");
  RecordingManifest m;
  m.lidar.port = lidar_port;
  m.imu.port = imu_port;
  m.wheel.dbc = "liwo_wheel.dbc";
  m.wheel.message = "WHEEL_PULSES";
  m.wheel.signal_left = "PULSE_RL";
  m.wheel.signal_right = "PULSE_RR";
  m.wheel.ticks_per_rev = 96;
  m.wheel.diameter_left_m = m.wheel.diameter_right_m = 0.65;
  m.wheel.track_width_m = 1.6;
  m.ground_truth = "ground_truth.tum";
  saveManifest(dir / "manifest.yaml", m);
  return dir / "manifest.yaml";
}

TEST_F(RecordProgram, TwoPortsEveryDatagramByteIdenticalInTimeOrder) {
  const uint16_t p1 = port(0), p2 = port(1);
  const fs::path tpl = writeTemplate(work_ / "tpl", p1, p2);
  start({"--out", rec_.string(), "--udp", std::to_string(p1), "--udp", std::to_string(p2), "--bind", "127.0.0.1",
         "--template", tpl.string(), "--flush-ms", "50"});
  ASSERT_TRUE(waitReady()) << err();
  UdpSender s1("127.0.0.1", p1), s2("127.0.0.1", p2);
  constexpr int kN = 400;
  for (int i = 0; i < kN; ++i) {
    ASSERT_TRUE(s1.send(payload(1, i)));
    ASSERT_TRUE(s2.send(payload(2, i)));
    if (i % 20 == 19) std::this_thread::sleep_for(1ms);
  }
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(::kill(pid_, SIGTERM), 0);
  ASSERT_EQ(waitExit(), 0) << err();

  pcap::ReadStatus end{};
  std::string error;
  const auto got = readPcap(rec_ / "lidar_imu.pcap", &end, &error);
  EXPECT_EQ(end, pcap::ReadStatus::End) << error;
  ASSERT_EQ(got.size(), 2u * kN);
  int next1 = 0, next2 = 0;
  int64_t last_t = 0;
  const uint16_t src1 = localPort(s1.fd()), src2 = localPort(s2.fd());
  for (const Got& g : got) {
    EXPECT_GE(g.t_ns, last_t) << "capture times must not go backwards";
    last_t = g.t_ns;
    EXPECT_EQ(g.src_ip, 0x7F000001u);
    if (g.dst_port == p1) {
      EXPECT_EQ(g.src_port, src1);
      EXPECT_EQ(g.payload, payload(1, next1)) << "port 1 datagram " << next1;
      ++next1;
    } else {
      ASSERT_EQ(g.dst_port, p2);
      EXPECT_EQ(g.src_port, src2);
      EXPECT_EQ(g.payload, payload(2, next2)) << "port 2 datagram " << next2;
      ++next2;
    }
  }
  EXPECT_EQ(next1, kN);
  EXPECT_EQ(next2, kN);
  // Kernel stamps: within the test's run, on the realtime clock.
  const int64_t now_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count();
  EXPECT_LT(now_ns - got.front().t_ns, int64_t{60} * 1'000'000'000);
  EXPECT_GT(got.back().t_ns, got.front().t_ns);

  // libpcap (what tcpdump and Wireshark use) reads the same records with the same nanosecond stamps.
  char errbuf[PCAP_ERRBUF_SIZE] = {};
  pcap_t* lib = pcap_open_offline_with_tstamp_precision((rec_ / "lidar_imu.pcap").c_str(),
                                                        PCAP_TSTAMP_PRECISION_NANO, errbuf);
  ASSERT_NE(lib, nullptr) << errbuf;
  EXPECT_EQ(pcap_datalink(lib), DLT_EN10MB);
  size_t lib_count = 0;
  pcap_pkthdr* h = nullptr;
  const u_char* bytes = nullptr;
  while (pcap_next_ex(lib, &h, &bytes) == 1) {
    ASSERT_LT(lib_count, got.size());
    const Got& g = got[lib_count++];
    EXPECT_EQ(int64_t{h->ts.tv_sec} * 1'000'000'000 + h->ts.tv_usec, g.t_ns);
    EXPECT_EQ(h->caplen, 14 + 20 + 8 + g.payload.size());
  }
  pcap_close(lib);
  EXPECT_EQ(lib_count, got.size());

  EXPECT_NE(out().find(fmt::format("udp port {}: {} datagrams", p1, kN)), std::string::npos) << out();
  EXPECT_NE(out().find(fmt::format("udp port {}: {} datagrams", p2, kN)), std::string::npos) << out();
  EXPECT_NE(out().find("kernel drops 0"), std::string::npos) << out();
  EXPECT_NE(err().find("closing the recording"), std::string::npos) << err();
  // The manifest: the template's sensors with this folder's file names and its own copy of the DBC.
  const RecordingManifest m = loadManifest(rec_);
  EXPECT_EQ(m.lidar_imu_pcap, "lidar_imu.pcap");
  EXPECT_EQ(m.wheels_log, "wheels.log");
  EXPECT_EQ(m.lidar.port, p1);
  EXPECT_EQ(m.imu.port, p2);
  EXPECT_TRUE(m.ground_truth.empty());
  EXPECT_NE(m.generator.find("liwo-record"), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(rec_ / "liwo_wheel.dbc"));
  EXPECT_EQ(fs::file_size(rec_ / "wheels.log"), 0u);
}

TEST_F(RecordProgram, KilledRecordingReadsBackUpToItsLastFlush) {
  const uint16_t p = port(0);
  start({"--out", rec_.string(), "--udp", std::to_string(p), "--bind", "127.0.0.1", "--flush-ms", "20"});
  ASSERT_TRUE(waitReady()) << err();
  UdpSender s("127.0.0.1", p);
  constexpr int kN = 200;
  for (int i = 0; i < kN; ++i) ASSERT_TRUE(s.send(payload(1, i)));
  // Kill it once everything has been flushed (within a few flush periods; waiting on the size, not a fixed
  // sleep, keeps this deterministic on a loaded machine).
  uintmax_t expected = 24;
  for (int i = 0; i < kN; ++i) expected += 16 + 42 + payload(1, i).size();
  for (int waited = 0; waited < 10000 && fs::file_size(rec_ / "lidar_imu.pcap") < expected; waited += 5)
    std::this_thread::sleep_for(5ms);
  EXPECT_EQ(fs::file_size(rec_ / "lidar_imu.pcap"), expected);
  ASSERT_EQ(::kill(pid_, SIGKILL), 0);
  EXPECT_EQ(waitExit(), 128 + SIGKILL);

  pcap::ReadStatus end{};
  std::string error;
  const fs::path pcap_path = rec_ / "lidar_imu.pcap";
  auto got = readPcap(pcap_path, &end, &error);
  EXPECT_EQ(end, pcap::ReadStatus::End) << error;
  ASSERT_EQ(got.size(), static_cast<size_t>(kN)) << "every flushed datagram survives the kill";
  for (int i = 0; i < kN; ++i) EXPECT_EQ(got[i].payload, payload(1, i));

  // A crash in the middle of writing a record (cut into its data, or into its header: 10 of its 16 header bytes
  // left): every full record reads back, the cut one is reported.
  const auto size = fs::file_size(pcap_path);
  for (uintmax_t cut : {uintmax_t{5}, uintmax_t{48 + payload(1, kN - 1).size()}}) {
    const fs::path copy = work_ / "cut.pcap";
    fs::copy_file(pcap_path, copy, fs::copy_options::overwrite_existing);
    fs::resize_file(copy, size - cut);
    got = readPcap(copy, &end, &error);
    EXPECT_EQ(end, pcap::ReadStatus::Error) << "cut " << cut;
    EXPECT_NE(error.find("truncated"), std::string::npos) << error;
    ASSERT_EQ(got.size(), static_cast<size_t>(kN - 1)) << "cut " << cut;
    EXPECT_EQ(got.back().payload, payload(1, kN - 2));
  }
}

TEST_F(RecordProgram, RotatesIntoNumberedFoldersBySize) {
  const uint16_t p = port(0);
  start({"--out", rec_.string(), "--udp", std::to_string(p), "--bind", "127.0.0.1", "--max-file-mb", "0.02"});
  ASSERT_TRUE(waitReady()) << err();
  UdpSender s("127.0.0.1", p);
  constexpr int kN = 120;
  for (int i = 0; i < kN; ++i) {
    ASSERT_TRUE(s.send(payload(1, i, 1000)));
    if (i % 10 == 9) std::this_thread::sleep_for(1ms);
  }
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(::kill(pid_, SIGTERM), 0);
  ASSERT_EQ(waitExit(), 0) << err();

  // 1058-byte records after a 24-byte header: 18 per 20000-byte file, so 120 datagrams need 7 folders.
  std::vector<Got> all;
  int parts = 0;
  for (int k = 1; fs::exists(record::partFolder(rec_, k)); ++k) {
    const fs::path f = record::partFolder(rec_, k) / "lidar_imu.pcap";
    EXPECT_LE(fs::file_size(f), 20000u) << f;
    EXPECT_TRUE(fs::exists(record::partFolder(rec_, k) / "wheels.log"));
    EXPECT_FALSE(fs::exists(record::partFolder(rec_, k) / "manifest.yaml")) << "no --template, no manifest";
    pcap::ReadStatus end{};
    const auto got = readPcap(f, &end);
    EXPECT_EQ(end, pcap::ReadStatus::End) << f;
    all.insert(all.end(), got.begin(), got.end());
    parts = k;
  }
  EXPECT_EQ(parts, 7);
  EXPECT_EQ(record::partFolder(rec_, 2).filename(), "rec.0002");
  ASSERT_EQ(all.size(), static_cast<size_t>(kN));
  for (int i = 0; i < kN; ++i) EXPECT_EQ(all[i].payload, payload(1, i, 1000)) << i;
  EXPECT_NE(out().find("in 7 folder(s)"), std::string::npos) << out();
}

TEST_F(RecordProgram, WriteErrorStopsWithErrnoAndExitStatusOne) {
  const uint16_t p = port(0);
  start({"--out", rec_.string(), "--udp", std::to_string(p), "--bind", "127.0.0.1", "--flush-ms", "10"}, 30000);
  ASSERT_TRUE(waitReady()) << err();
  UdpSender s("127.0.0.1", p);
  for (int i = 0; i < 100; ++i) {
    s.send(payload(1, i, 1000));  // may fail once the recorder has gone
    std::this_thread::sleep_for(1ms);
  }
  EXPECT_EQ(waitExit(), 1) << err();
  EXPECT_NE(err().find("File too large (errno 27)"), std::string::npos) << err();
  EXPECT_NE(err().find("lidar_imu.pcap"), std::string::npos) << err();
  // What reached the file before the limit is intact.
  const auto got = readPcap(rec_ / "lidar_imu.pcap");
  ASSERT_GE(got.size(), 10u);
  EXPECT_LE(got.size(), 29u);
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i].payload, payload(1, static_cast<int>(i), 1000));
}

// The round trip a user makes: a recording replayed by liwo-replay and captured by liwo-record holds the same
// datagrams per port, byte for byte, and the template's manifest.
TEST_F(RecordProgram, CapturesAReplayedRecordingByteForByte) {
  const fs::path tools = fs::path(LIWO_BINARY_DIR) / "tools";
  ASSERT_TRUE(fs::exists(tools / "liwo-sim") && fs::exists(tools / "liwo-replay"))
      << "build liwo-sim, liwo-replay";
  const fs::path sim = work_ / "sim";
  ASSERT_EQ(std::system((tools / "liwo-sim")
                            .string()
                            .append(" --scene urban_loop --duration 2 --out ")
                            .append(sim.string())
                            .append(" >/dev/null 2>&1")
                            .c_str()),
            0);
  const RecordingManifest m = loadManifest(sim);
  const int base = 20000 + port(0) % 30000;  // offset so that the replayed ports are this test's own
  const int offset = base - m.lidar.port;
  const auto shifted = [&](int p) { return static_cast<uint16_t>(p + offset); };
  ASSERT_LT(base + 6000, 65536);
  start({"--out", rec_.string(), "--bind", "127.0.0.1", "--template", sim.string(), "--udp",
         std::to_string(shifted(m.lidar.port)), "--udp", std::to_string(shifted(m.lidar.position_port)), "--udp",
         std::to_string(shifted(m.imu.port))});
  ASSERT_TRUE(waitReady()) << err();
  const std::string replay = (tools / "liwo-replay").string() + " --recording " + sim.string() +
                             " --only lidar,imu --dest 127.0.0.1 --port-offset " + std::to_string(offset) + " >" +
                             (work_ / "replay.txt").string() + " 2>&1";
  ASSERT_EQ(std::system(replay.c_str()), 0) << slurp(work_ / "replay.txt");
  std::this_thread::sleep_for(200ms);
  ASSERT_EQ(::kill(pid_, SIGTERM), 0);
  ASSERT_EQ(waitExit(), 0) << err();

  std::map<uint16_t, std::vector<std::vector<uint8_t>>> want, got;
  for (const Got& g : readPcap(sim / m.lidar_imu_pcap)) want[shifted(g.dst_port)].push_back(g.payload);
  pcap::ReadStatus end{};
  for (const Got& g : readPcap(rec_ / "lidar_imu.pcap", &end)) got[g.dst_port].push_back(g.payload);
  EXPECT_EQ(end, pcap::ReadStatus::End);
  ASSERT_EQ(want.size(), 3u);
  for (const auto& [p, payloads] : want) {
    ASSERT_EQ(got[p].size(), payloads.size()) << "port " << p;
    EXPECT_TRUE(got[p] == payloads) << "port " << p;
  }
  const RecordingManifest r = loadManifest(rec_);
  EXPECT_EQ(r.lidar.model, m.lidar.model);
  EXPECT_TRUE(r.lidar.T_imu_lidar.isApprox(m.lidar.T_imu_lidar));
  EXPECT_EQ(r.wheel.message, m.wheel.message);
  EXPECT_TRUE(fs::exists(rec_ / r.wheel.dbc));
}

TEST_F(RecordProgram, RefusesBadArguments) {
  start({"--out", rec_.string()});
  EXPECT_EQ(waitExit(), 1);
  EXPECT_NE(err().find("nothing to record"), std::string::npos) << err();

  start({"--out", rec_.string(), "--udp", std::to_string(port(0)), "--bind", "localhost"});
  EXPECT_EQ(waitExit(), 1);
  EXPECT_NE(err().find("not a numeric IPv4 address"), std::string::npos) << err();

  fs::create_directories(rec_);
  std::ofstream(rec_ / "old.pcap") << "x";
  start({"--out", rec_.string(), "--udp", std::to_string(port(0))});
  EXPECT_EQ(waitExit(), 1);
  EXPECT_NE(err().find("exists and is not an empty folder"), std::string::npos) << err();
  EXPECT_EQ(slurp(rec_ / "old.pcap"), "x");
}

}  // namespace
}  // namespace liwo
