// liwo-replay end to end on loopback: a 3 s liwo-sim recording replayed at 1x with --only lidar,imu to
// per-process UDP ports (--port-offset) must arrive complete and byte-identical, at roughly the recorded pace
// (a loose bound only: timing performance belongs in reports, not in test assertions). The printed liwod config
// must pass `liwod --check-config`, and a missing CAN interface must fail with a clear message.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/udp_receiver.hpp"
#include "liwo/tools/recording.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;

fs::path binaryDir() {
  const char* e = std::getenv("LIWO_BINARY_DIR");
  return e != nullptr && *e != '\0' ? fs::path(e) : fs::path(LIWO_BINARY_DIR);
}

// Runs a shell command, returns its exit status and (if given) its combined output.
int shell(const std::string& cmd, std::string* output = nullptr) {
  const std::string full = cmd + " 2>&1";
  FILE* p = ::popen(full.c_str(), "r");
  if (p == nullptr) return -1;
  std::string out;
  char buf[4096];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  if (output != nullptr) *output = out;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

struct Received {
  std::vector<std::vector<uint8_t>> payloads;
  std::vector<int64_t> kernel_t_ns;
};

class ReplayLoopback : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("liwo_replay_it_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    const fs::path sim = binaryDir() / "tools/liwo-sim";
    ASSERT_TRUE(fs::exists(sim)) << sim << " not built";
    std::string out;
    ASSERT_EQ(
        shell(sim.string() + " --scene urban_loop --seed 1 --duration 3 --out " + (dir_ / "rec").string(), &out),
        0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path replayBin() { return binaryDir() / "tools/liwo-replay"; }
  static fs::path dir_;
};
fs::path ReplayLoopback::dir_;

TEST_F(ReplayLoopback, EveryDatagramArrivesByteIdenticalAtTheRecordedPace) {
  const fs::path rec = dir_ / "rec";
  const RecordingManifest m = loadManifest(rec);
  const int offset = 20000 + static_cast<int>(::getpid() % 2000) * 10;  // per process: ctest runs in parallel
  // The recording's datagrams per destination port, in order, with their capture times.
  std::map<uint16_t, std::vector<std::vector<uint8_t>>> expected;
  std::map<uint16_t, std::vector<int64_t>> expected_t;
  pcap::PcapReader pr;
  ASSERT_TRUE(pr.open((rec / m.lidar_imu_pcap).string())) << pr.error();
  pcap::UdpDatagram d;
  while (pr.next(d) == pcap::ReadStatus::Datagram) {
    expected[d.dst_port].emplace_back(d.payload.begin(), d.payload.end());
    expected_t[d.dst_port].push_back(d.t_ns);
  }
  ASSERT_EQ(expected.size(), 3u);
  ASSERT_GT(expected[static_cast<uint16_t>(m.imu.port)].size(), 500u);

  std::map<uint16_t, std::unique_ptr<UdpReceiver>> rx;
  for (const auto& [port, list] : expected) {
    UdpReceiverConfig c;
    c.port = static_cast<uint16_t>(port + offset);
    c.rcvbuf_bytes = 16 << 20;
    rx.emplace(port, std::make_unique<UdpReceiver>(c));
  }
  std::map<uint16_t, Received> got;
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (auto& [port, r] : rx) {
    Received* g = &got[port];
    UdpReceiver* rr = r.get();
    threads.emplace_back([g, rr, &stop] {
      while (!stop.load()) {
        for (const UdpDatagram& x : rr->receive(50)) {
          g->payloads.emplace_back(x.bytes.begin(), x.bytes.end());
          g->kernel_t_ns.push_back(x.kernel_t_ns);
        }
      }
    });
  }
  std::string out;
  const fs::path report = dir_ / "report.json";
  const int rc = shell(replayBin().string() + " --recording " + rec.string() + " --only lidar,imu --port-offset " +
                           std::to_string(offset) + " --report-json " + report.string(),
                       &out);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  stop = true;
  for (auto& [port, r] : rx) r->interrupt();
  for (auto& t : threads) t.join();
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("jitter"), std::string::npos) << out;
  std::cout << out;

  for (const auto& [port, list] : expected) {
    const Received& g = got[port];
    EXPECT_EQ(rx[port]->stats().kernel_drops, 0u) << "port " << port;
    ASSERT_EQ(g.payloads.size(), list.size()) << "port " << port << ": datagrams lost or added";
    for (size_t i = 0; i < list.size(); ++i)
      ASSERT_EQ(g.payloads[i], list[i]) << "port " << port << " datagram " << i;
  }
  // Pace: arrival offsets follow the capture offsets. Loose bounds (a shared 2-core CI machine): the IMU
  // stream's span within 10 % + 0.3 s, and the median arrival error relative to the first under 20 ms.
  const uint16_t imu = static_cast<uint16_t>(m.imu.port);
  const auto& ta = got[imu].kernel_t_ns;
  const auto& te = expected_t[imu];
  ASSERT_GT(ta.front(), 0);
  const double span_rec = 1e-9 * static_cast<double>(te.back() - te.front());
  const double span_got = 1e-9 * static_cast<double>(ta.back() - ta.front());
  EXPECT_NEAR(span_got, span_rec, 0.1 * span_rec + 0.3);
  std::vector<double> err;
  for (size_t i = 0; i < ta.size(); ++i)
    err.push_back(std::abs(1e-9 * static_cast<double>((ta[i] - ta.front()) - (te[i] - te.front()))));
  std::nth_element(err.begin(), err.begin() + static_cast<std::ptrdiff_t>(err.size() / 2), err.end());
  EXPECT_LT(err[err.size() / 2], 0.020);
  std::ifstream js(report);
  std::stringstream ss;
  ss << js.rdbuf();
  EXPECT_NE(ss.str().find("\"p99\""), std::string::npos);
}

TEST_F(ReplayLoopback, MissingCanInterfaceIsAClearErrorUnlessWheelsAreExcluded) {
  std::string out;
  const std::string base = replayBin().string() + " --recording " + (dir_ / "rec").string();
  const int rc = shell(base + " --duration 0.2 --can-iface liwonocan7", &out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("liwonocan7"), std::string::npos) << out;
  EXPECT_NE(out.find("ip link add dev liwonocan7 type vcan"), std::string::npos) << out;
  const int offset = 40000 + static_cast<int>(::getpid() % 1500) * 10;  // ports stay <= 65535
  EXPECT_EQ(shell(base + " --duration 0.2 --only lidar,imu --can-iface liwonocan7 --port-offset " +
                      std::to_string(offset),
                  &out),
            0)
      << out;
  EXPECT_EQ(shell(base + " --rate 50", &out), 2) << out;
  EXPECT_EQ(shell(base + " --drop-imu 1.5", &out), 2) << out;
  EXPECT_EQ(shell(base + " --clock-jump wheel:1:1", &out), 2) << out;
}

TEST_F(ReplayLoopback, PrintedConfigPassesLiwodCheckConfig) {
  const fs::path liwod = binaryDir() / "daemon/liwod";
  ASSERT_TRUE(fs::exists(liwod)) << liwod << " not built";
  for (const std::string only : {"", " --only lidar,imu"}) {
    std::string yaml;
    ASSERT_EQ(
        shell(replayBin().string() + " --recording " + (dir_ / "rec").string() + " --print-config" + only, &yaml),
        0)
        << yaml;
    EXPECT_NE(yaml.find(only.empty() ? "mode: liwo" : "mode: lio"), std::string::npos) << yaml;
    const fs::path cfg = dir_ / "liwod.yaml";
    std::ofstream(cfg) << yaml;
    std::string out;
    EXPECT_EQ(shell(liwod.string() + " --config " + cfg.string() + " --check-config", &out), 0)
        << "liwod rejects the printed config:\n"
        << out << "\n"
        << yaml;
  }
}

}  // namespace
}  // namespace liwo
