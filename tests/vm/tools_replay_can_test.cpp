// liwo-replay's CAN side on a real kernel bus (vcan0): the wheel frames of a recording, replayed through the
// replay engine onto SocketCAN, arrive identical and in order on a second socket, at the recorded pace (loose
// bound), and the wheel faults (bad checksum, counter jump) are what the wheel decoder then rejects. Needs
// can, can-raw and vcan (tests/vm/run-in-vm.sh provides them); skips without, fails with LIWO_REQUIRE_VCAN=1.
#include <gtest/gtest.h>
#include <linux/can.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/dbc.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/socketcan.hpp"
#include "liwo/drivers/wheel_decoder.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/replay.hpp"

namespace liwo::replay {
namespace {

namespace fs = std::filesystem;

std::string iface() {
  const char* e = std::getenv("LIWO_VCAN_IFACE");
  return e != nullptr && *e != '\0' ? e : "vcan0";
}

// "" when vcan is usable (created and set up if we may), else why not.
std::string vcanReady() {
  const int fd = ::socket(AF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return std::string("socket(AF_CAN): ") + std::strerror(errno);
  ::close(fd);
  const std::string n = iface();
  if (if_nametoindex(n.c_str()) == 0) {
    (void)std::system("modprobe vcan >/dev/null 2>&1");
    (void)std::system(("ip link add dev " + n + " type vcan >/dev/null 2>&1").c_str());
  }
  if (if_nametoindex(n.c_str()) == 0) return n + " does not exist and could not be created";
  (void)std::system(("ip link set " + n + " up >/dev/null 2>&1").c_str());
  return "";
}

#define REQUIRE_VCAN()                                                                         \
  do {                                                                                         \
    const std::string why = vcanReady();                                                       \
    if (!why.empty()) {                                                                        \
      const char* req = std::getenv("LIWO_REQUIRE_VCAN");                                      \
      if (req != nullptr && std::string(req) == "1") FAIL() << "LIWO_REQUIRE_VCAN=1: " << why; \
      GTEST_SKIP() << why << " (run via tests/vm/run-in-vm.sh)";                               \
    }                                                                                          \
  } while (0)

constexpr int kFrames = 100;             // 2 s at 50 Hz
constexpr int64_t kStepNs = 20'000'000;  // 50 Hz

// A recording with an empty pcap and kFrames WHEEL_PULSES frames.
fs::path writeRecording() {
  const fs::path dir = fs::temp_directory_path() / ("liwo_replay_vm_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  fs::copy_file(fs::path(LIWO_SOURCE_DIR) / "config/dbc/liwo_wheel.dbc", dir / "liwo_wheel.dbc",
                fs::copy_options::overwrite_existing);
  RecordingManifest m;
  m.wheel.dbc = "liwo_wheel.dbc";
  m.wheel.message = "WHEEL_PULSES";
  m.wheel.signal_left = "PULSE_RL";
  m.wheel.signal_right = "PULSE_RR";
  m.wheel.signal_counter = "COUNTER";
  m.wheel.signal_checksum = "CHECKSUM";
  m.wheel.checksum_kind = "liwo_sum8";
  m.wheel.ticks_per_rev = 96;
  m.wheel.diameter_left_m = m.wheel.diameter_right_m = 0.65;
  m.wheel.track_width_m = 1.6;
  m.ground_truth = "";
  saveManifest(dir / "manifest.yaml", m);
  pcap::PcapWriter w;
  w.open((dir / "lidar_imu.pcap").string());
  w.close();
  const DbcDatabase db = loadDbc(dir / "liwo_wheel.dbc");
  const DbcMessage* msg = db.message("WHEEL_PULSES");
  std::ofstream log(dir / "wheels.log");
  CandumpWriter cw(log);
  for (int i = 0; i < kFrames; ++i) {
    CanFrame f = dbcEmptyFrame(*msg);
    f.t_ns = 1'699'999'200'000'000'000 + i * kStepNs;
    dbcInsertRaw(*msg->signal("PULSE_RL"), (65000 + 12 * i) % 65536, f);
    dbcInsertRaw(*msg->signal("PULSE_RR"), (65000 + 13 * i) % 65536, f);
    dbcInsertRaw(*msg->signal("COUNTER"), i % 16, f);
    fillLiwoSum8(*msg->signal("CHECKSUM"), f);
    cw.write(f, "vcan0");
  }
  return dir;
}

// Replays dir onto the interface (engine on a thread) and returns what a second socket received.
std::vector<CanFrame> replayAndReceive(const Options& opt, const fs::path& dir, FaultCounts* faults = nullptr) {
  const RecordingManifest m = loadManifest(dir);
  Planner planner(opt, m, dir / "manifest.yaml");
  SocketCanConfig rc;
  rc.iface = iface();
  rc.error_frames = false;
  SocketCan rx(rc);
  SocketCanConfig tc = rc;
  SocketCan tx(tc);
  Transport t;
  t.can = [&tx](const CanFrame& f) { return tx.send(f); };
  Report report;
  std::thread sender([&] { report = run(planner, t, opt, nullptr); });
  std::vector<CanFrame> got;
  CanFrame f;
  int idle_ms = 0;
  while (idle_ms < 1500) {  // until the bus has been quiet for 1.5 s after the last frame
    if (rx.read(f, 100) == CanReadStatus::Frame) {
      got.push_back(f);
      idle_ms = 0;
    } else {
      idle_ms += 100;
    }
  }
  sender.join();
  EXPECT_EQ(report.streams[static_cast<size_t>(Stream::Wheel)].send_errors, 0u);
  std::cout << formatReport(report);
  if (faults != nullptr) *faults = report.faults;
  return got;
}

TEST(ReplayCan, WheelFramesArriveIdenticalInOrderAtTheRecordedPace) {
  REQUIRE_VCAN();
  const fs::path dir = writeRecording();
  Options opt;
  opt.recording = dir;
  parseOnly("wheel", opt);
  opt.can_iface = iface();
  const std::vector<CanFrame> got = replayAndReceive(opt, dir);
  std::ifstream log(dir / "wheels.log");
  CandumpReader reader(log);
  std::vector<CanFrame> expected;
  CandumpRecord r;
  while (reader.next(r)) expected.push_back(r.frame);
  ASSERT_EQ(got.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(got[i].id, expected[i].id) << i;
    EXPECT_EQ(got[i].extended, expected[i].extended) << i;
    ASSERT_EQ(got[i].len, expected[i].len) << i;
    EXPECT_EQ(0, std::memcmp(got[i].data.data(), expected[i].data.data(), expected[i].len)) << "frame " << i;
  }
  // Kernel receive stamps follow the recorded 20 ms steps: the span within 15 % + 0.3 s (TCG is slow).
  const double span = 1e-9 * static_cast<double>(got.back().t_ns - got.front().t_ns);
  EXPECT_NEAR(span, 1e-9 * static_cast<double>((kFrames - 1) * kStepNs), 0.15 * 1.98 + 0.3);
  fs::remove_all(dir);
}

TEST(ReplayCan, WheelFaultsReachTheBusAndTheDecoderRejectsThem) {
  REQUIRE_VCAN();
  const fs::path dir = writeRecording();
  Options opt;
  opt.recording = dir;
  parseOnly("wheel", opt);
  opt.can_iface = iface();
  opt.rate = 4.0;  // 0.5 s
  opt.faults.seed = 5;
  opt.faults.bad_wheel_checksum = 0.1;
  opt.faults.wheel_counter_jump_s = 0.25;  // replay time: frame 50 on
  FaultCounts counts;
  const std::vector<CanFrame> got = replayAndReceive(opt, dir, &counts);
  ASSERT_EQ(got.size(), static_cast<size_t>(kFrames));
  WheelDecoderConfig wc;
  wc.message_name = "WHEEL_PULSES";
  wc.left_signal = "PULSE_RL";
  wc.right_signal = "PULSE_RR";
  wc.counter_signal = "COUNTER";
  wc.checksum_signal = "CHECKSUM";
  wc.checksum = WheelChecksumKind::LiwoSum8;
  wc.ticks_per_rev = 96;
  wc.left_diameter_m = wc.right_diameter_m = 0.65;
  WheelDecoder dec(loadDbc(dir / "liwo_wheel.dbc"), wc);
  for (const CanFrame& f : got) dec.push(f);
  EXPECT_GT(counts.wheel_bad_checksum, 0u);
  EXPECT_EQ(static_cast<uint64_t>(dec.stats().checksum_errors), counts.wheel_bad_checksum);
  EXPECT_EQ(counts.wheel_counter_jumped, 50u);
  EXPECT_GE(dec.stats().counter_gaps, 1);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace liwo::replay
