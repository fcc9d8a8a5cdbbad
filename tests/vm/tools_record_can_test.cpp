// liwo-record's CAN capture on a real kernel bus (vcan0): frames sent by another socket land in wheels.log as
// candump lines with kernel stamps, and the drivers' candump reader gets every frame back unchanged (classic,
// extended, CAN FD). Needs vcan0 (tests/vm/run-in-vm.sh provides one); without it skips, or fails when
// LIWO_REQUIRE_VCAN=1.
#include <gtest/gtest.h>
#include <linux/can.h>
#include <net/if.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/socketcan.hpp"
#include "liwo/tools/recorder.hpp"

namespace liwo {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string iface() {
  const char* e = std::getenv("LIWO_VCAN_IFACE");
  return e != nullptr && *e != '\0' ? e : "vcan0";
}

bool requireVcan() {
  const char* e = std::getenv("LIWO_REQUIRE_VCAN");
  return e != nullptr && std::string(e) == "1";
}

// Why vcan is unusable here, or "" when it is up (created first if we may).
std::string prepareVcan() {
  const int fd = ::socket(AF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return std::string("socket(AF_CAN) failed: ") + std::strerror(errno) + " (kernel without can-raw)";
  ::close(fd);
  const std::string n = iface();
  if (if_nametoindex(n.c_str()) == 0) {
    [[maybe_unused]] int r = std::system("modprobe vcan >/dev/null 2>&1");
    r = std::system(("ip link add dev " + n + " type vcan >/dev/null 2>&1").c_str());
  }
  if (if_nametoindex(n.c_str()) == 0) return n + " does not exist and could not be created";
  [[maybe_unused]] const int r = std::system(("ip link set " + n + " up >/dev/null 2>&1").c_str());
  return "";
}

#define LIWO_REQUIRE_VCAN_OR_SKIP()                                                                    \
  do {                                                                                                 \
    const std::string why = prepareVcan();                                                             \
    if (!why.empty()) {                                                                                \
      if (requireVcan()) FAIL() << "LIWO_REQUIRE_VCAN=1 but " << why;                                  \
      GTEST_SKIP() << "vcan test skipped: " << why << " (run tests/vm/run-in-vm.sh, or set up vcan0)"; \
    }                                                                                                  \
  } while (0)

CanFrame frame(int i) {
  CanFrame f;
  f.extended = i % 5 == 1;
  f.id = f.extended ? 0x18FF0000u + static_cast<uint32_t>(i) : 0x100u + static_cast<uint32_t>(i % 0x600);
  f.fd = i % 7 == 3;
  f.fd_flags = f.fd ? 0x1 : 0;  // bit-rate switch
  f.len = f.fd ? (i % 2 == 0 ? 64 : 12) : static_cast<uint8_t>(i % 9);
  for (int k = 0; k < f.len; ++k) f.data[k] = static_cast<uint8_t>(i * 11 + k);
  return f;
}

TEST(ToolsRecordCan, EveryFrameInTheCandumpLogWithKernelStamps) {
  LIWO_REQUIRE_VCAN_OR_SKIP();
  const fs::path dir = fs::temp_directory_path() / ("liwo_record_can_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  record::RecorderOptions opt;
  opt.dir = dir / "rec";
  opt.can_iface = iface();
  opt.flush_ms = 20;
  std::vector<CandumpRecord> got;
  record::RecorderStats stats;
  {
    record::Recorder rec(opt);
    const int stop = ::eventfd(0, EFD_CLOEXEC);
    ASSERT_GE(stop, 0);
    bool run_ok = false;
    std::thread t([&] { run_ok = rec.run(stop); });

    SocketCanConfig c;
    c.iface = iface();
    SocketCan tx(c);
    const int64_t start_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
            .count();
    constexpr int kN = 300;
    int sent = 0;
    for (int i = 0; i < kN; ++i) {
      if (!tx.send(frame(i))) {  // vcan queue full: let the recorder catch up and retry once
        std::this_thread::sleep_for(5ms);
        if (!tx.send(frame(i))) {
          ADD_FAILURE() << "cannot send frame " << i << ": " << tx.lastError();
          break;
        }
      }
      ++sent;
      if (i % 25 == 24) std::this_thread::sleep_for(2ms);
    }
    std::this_thread::sleep_for(300ms);
    const uint64_t one = 1;
    EXPECT_EQ(::write(stop, &one, sizeof one), static_cast<ssize_t>(sizeof one));  // the thread must end
    t.join();
    ::close(stop);
    EXPECT_TRUE(run_ok) << rec.error();
    ASSERT_TRUE(rec.finish()) << rec.error();
    stats = rec.stats();
    EXPECT_EQ(stats.can.rx_dropped, 0) << "the kernel dropped frames for the recorder: "
                                       << record::statsText(stats);

    std::ifstream in(opt.dir / "wheels.log");
    ASSERT_TRUE(in.good());
    CandumpReader reader(in);
    CandumpRecord r;
    while (reader.next(r)) got.push_back(r);
    EXPECT_EQ(reader.errorCount(), 0);
    ASSERT_EQ(sent, kN);
    ASSERT_EQ(got.size(), static_cast<size_t>(kN));
    int64_t last_ns = 0;
    for (int i = 0; i < kN; ++i) {
      const CanFrame want = frame(i);
      const CanFrame& f = got[i].frame;
      EXPECT_EQ(got[i].iface, iface());
      EXPECT_EQ(f.id, want.id) << i;
      EXPECT_EQ(f.extended, want.extended) << i;
      EXPECT_EQ(f.fd, want.fd) << i;
      EXPECT_EQ(f.len, want.len) << i;
      EXPECT_EQ(0, std::memcmp(f.data.data(), want.data.data(), want.len)) << i;
      EXPECT_GE(f.t_ns, last_ns) << "log times must not go backwards";
      EXPECT_GE(f.t_ns, start_ns - 1'000'000) << "a kernel stamp from this run (candump keeps microseconds)";
      last_ns = f.t_ns;
    }
  }
  EXPECT_EQ(stats.can_frames, 300u);
  EXPECT_EQ(stats.can.missing_timestamps, 0);
  EXPECT_NE(record::statsText(stats).find("can " + iface() + ": 300 frames logged"), std::string::npos)
      << record::statsText(stats);
  EXPECT_EQ(fs::file_size(opt.dir / "lidar_imu.pcap"), 24u);  // no UDP port: a valid, empty pcap
  fs::remove_all(dir);
}

}  // namespace
}  // namespace liwo
