// The installed programs as a user meets them: liwod --check-config answers OK or names the errors (exit
// 0/1); liwod runs on loopback and stops cleanly on SIGTERM; a busy port or a missing CAN interface is a critical
// error naming the key (exit 1); an invalid config at start is exit 78; liwo-echo records published odometry to
// TUM; the systemd units verify.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <liwo/daemon/publisher.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>

#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

fs::path binaryDir() {
  const char* env = std::getenv("LIWO_BINARY_DIR");
  return env != nullptr && *env != '\0' ? fs::path(env) : fs::path(LIWO_BINARY_DIR);
}

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

RunResult run(const std::string& cmd) {
  RunResult r;
  std::FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

class DaemonProgramTest : public ::testing::Test {
 protected:
  void SetUp() override {
    liwod_ = binaryDir() / "daemon" / "liwod";
    echo_ = binaryDir() / "tools" / "liwo-echo";
    dir_ = fs::temp_directory_path() / ("liwo_prog_" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  fs::path liwod_, echo_, dir_;
};

TEST_F(DaemonProgramTest, CheckConfigSaysOkForTheShippedProfile) {
  ASSERT_TRUE(fs::exists(liwod_)) << liwod_ << " not built";
  const RunResult r = run(liwod_.string() + " --config " +
                          (liwo::test::sourceDir() / "config/liwod.yaml").string() + " --check-config");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output, "OK\n");
}

TEST_F(DaemonProgramTest, CheckConfigListsEveryErrorWithItsKey) {
  ASSERT_TRUE(fs::exists(liwod_));
  const fs::path cfg =
      write("bad.yaml", "mode: lio\nsensors: {lidar: {model: VLP-16, prot: 2368}}\ndeadline_ms: 0\n");
  const RunResult r = run(liwod_.string() + " --config " + cfg.string() + " --check-config");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("sensors.lidar.prot: unknown key (did you mean 'port'?)"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("deadline_ms: must be in [1, 1000], got 0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("sensors.imu: missing (required by mode lio)"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("OK"), std::string::npos);
}

TEST_F(DaemonProgramTest, CheckConfigOfAMissingFileFails) {
  ASSERT_TRUE(fs::exists(liwod_));
  const RunResult r = run(liwod_.string() + " --config " + (dir_ / "nope.yaml").string() + " --check-config");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("cannot read config file"), std::string::npos) << r.output;
}

TEST_F(DaemonProgramTest, InvalidConfigAtStartIsExitCode78) {
  ASSERT_TRUE(fs::exists(liwod_));
  const fs::path cfg = write("bad.yaml", "mode: fly\n");
  const RunResult r = run(liwod_.string() + " --config " + cfg.string());
  EXPECT_EQ(r.exit_code, 78) << r.output;
  EXPECT_NE(r.output.find("mode: must be one of lidar, lio, liwo"), std::string::npos) << r.output;
}

// A UDP port on 127.0.0.1 that is free now (bound and released), or held while `hold` is true.
struct UdpPort {
  int fd = -1;
  uint16_t port = 0;
  explicit UdpPort(bool hold) {
    fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
      socklen_t len = sizeof a;
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
      port = ntohs(a.sin_port);
    }
    if (!hold) close();
  }
  void close() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  ~UdpPort() { close(); }
};

int testDomain() {
  return 100 + static_cast<int>(getpid() % 100);
}

TEST_F(DaemonProgramTest, RunsOnLoopbackAndStopsCleanlyOnSigterm) {
  ASSERT_TRUE(fs::exists(liwod_));
  UdpPort lidar(false);
  ASSERT_NE(lidar.port, 0);
  const fs::path cfg = write(
      "lidar.yaml", "mode: lidar\nsensors: {lidar: {model: VLP-16, bind_address: 127.0.0.1, port: " +
                        std::to_string(lidar.port) + "}}\ndds: {domain: " + std::to_string(testDomain()) + "}\n");
  const auto t0 = std::chrono::steady_clock::now();
  // --preserve-status: the exit code is liwod's own after SIGTERM, not timeout's.
  const RunResult r =
      run("timeout --preserve-status -s TERM 1.5 " + liwod_.string() + " --config " + cfg.string());
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("liwod starting: mode lidar"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stopped: 0 sweeps processed"), std::string::npos) << r.output;
  EXPECT_LT(wall_s, 1.5 + 1.0) << "shutdown took longer than 1 s";
}

TEST_F(DaemonProgramTest, SocketInUseIsACriticalErrorNamingTheKey) {
  ASSERT_TRUE(fs::exists(liwod_));
  UdpPort taken(true);
  ASSERT_NE(taken.port, 0);
  const fs::path cfg =
      write("busy.yaml", "mode: lidar\nsensors: {lidar: {model: VLP-16, bind_address: 127.0.0.1, port: " +
                             std::to_string(taken.port) + "}}\n");
  const RunResult r = run(liwod_.string() + " --config " + cfg.string());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("critical"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("sensors.lidar"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(std::to_string(taken.port)), std::string::npos) << r.output;
}

TEST_F(DaemonProgramTest, MissingCanInterfaceIsACriticalErrorNamingTheKey) {
  ASSERT_TRUE(fs::exists(liwod_));
  UdpPort lidar(false), imu(false);
  const std::string dbc = (liwo::test::sourceDir() / "config/dbc/liwo_wheel.dbc").string();
  const fs::path cfg =
      write("nocan.yaml", "mode: liwo\nsensors:\n  lidar: {model: VLP-16, bind_address: 127.0.0.1, port: " +
                              std::to_string(lidar.port) + "}\n  imu: {port: " + std::to_string(imu.port) +
                              ", bind_address: 127.0.0.1}\n"
                              "  can:\n    iface: liwonocan7\n    dbc: " +
                              dbc +
                              "\n    wheel: {kind: pulse, left: {message: WHEEL_PULSES, signal: "
                              "PULSE_RL}, right: {message: WHEEL_PULSES, signal: PULSE_RR}, "
                              "ticks_per_rev: 96, diameter_left_m: 0.65, diameter_right_m: 0.65, "
                              "track_width_m: 1.6}\nextrinsics:\n  T_imu_lidar: {xyz: [0, 0, 0], "
                              "rpy_deg: [0, 0, 0]}\n  T_imu_wheel: {xyz: [0, 0, 0], rpy_deg: [0, 0, "
                              "0]}\n");
  const RunResult r = run(liwod_.string() + " --config " + cfg.string());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("critical"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("sensors.can.iface"), std::string::npos) << r.output;
}

TEST_F(DaemonProgramTest, EchoRecordsOdometryAsTum) {
  ASSERT_TRUE(fs::exists(echo_)) << echo_ << " not built";
  // Loopback only, random domain: nothing leaves this host and parallel runs do not meet.
  setenv("CYCLONEDDS_URI",
         "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/>"
         "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto"
         "</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>",
         1);
  std::random_device rd;
  liwo::daemon::DdsConfig dds;
  dds.domain = 100 + static_cast<int>(rd() % 100);
  liwo::daemon::Publisher pub(dds);
  const fs::path tum = dir_ / "out.tum";
  const std::string cmd = echo_.string() + " --domain " + std::to_string(dds.domain) +
                          " --topic rt/liwo/odometry --count 5 --timeout 20 --tum " + tum.string();
  RunResult result;
  std::thread echo([&] { result = run(cmd); });
  // Publish until liwo-echo has its five messages (it exits) or 20 s pass.
  std::atomic<bool> echo_done{false};
  std::thread watcher([&] {
    echo.join();
    echo_done = true;
  });
  int i = 0;
  const auto end = std::chrono::steady_clock::now() + 25s;
  while (!echo_done && std::chrono::steady_clock::now() < end) {
    if (pub.matchedReaders(liwo::daemon::TopicKind::kOdometry) > 0) {
      liwo::daemon::OdometryOut o;
      o.t_ns = 1'000'000'000 + static_cast<int64_t>(i) * 100'000'000;
      o.p = {1.0 * i, 2.0, 3.0};
      pub.publishOdometry(o);
      ++i;
    }
    std::this_thread::sleep_for(20ms);
  }
  watcher.join();
  EXPECT_EQ(result.exit_code, 0) << result.output;
  std::ifstream in(tum);
  std::string line;
  int lines = 0;
  double prev_t = -1.0;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    double t, x, y, z, qx, qy, qz, qw;
    ASSERT_TRUE(static_cast<bool>(s >> t >> x >> y >> z >> qx >> qy >> qz >> qw)) << line;
    EXPECT_GT(t, prev_t);
    EXPECT_NEAR(x, (t - 1.0) * 10.0, 1e-6);  // x = i, t = 1 + 0.1 i
    EXPECT_DOUBLE_EQ(y, 2.0);
    EXPECT_DOUBLE_EQ(qw, 1.0);
    prev_t = t;
    ++lines;
  }
  EXPECT_EQ(lines, 5);
}

TEST_F(DaemonProgramTest, EchoTimesOutWithExitCode1WhenNothingIsPublished) {
  ASSERT_TRUE(fs::exists(echo_));
  setenv("CYCLONEDDS_URI",
         "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/>"
         "</Interfaces><AllowMulticast>false</AllowMulticast></General></Domain></CycloneDDS>",
         1);
  const RunResult r = run(echo_.string() + " --domain 229 --topic rt/liwo/status --count 1 --timeout 0.3");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("0 of 1 messages"), std::string::npos) << r.output;
}

TEST_F(DaemonProgramTest, SystemdUnitsVerify) {
  if (run("command -v systemd-analyze").exit_code != 0) GTEST_SKIP() << "systemd-analyze not installed";
  ASSERT_TRUE(fs::exists(liwod_));
  // The units name the installed binary; point them at the built one so verify can check the command.
  for (const std::string unit : {"liwod.service", "liwod@.service"}) {
    const fs::path src = binaryDir() / "systemd" / unit;
    ASSERT_TRUE(fs::exists(src)) << src;
    std::ifstream in(src);
    std::stringstream text;
    text << in.rdbuf();
    std::string s = text.str();
    // The installed path is the first word after "ExecStart="; swap every occurrence for the built binary.
    const size_t eq = s.find("ExecStart=");
    ASSERT_NE(eq, std::string::npos);
    const std::string installed = s.substr(eq + 10, s.find(' ', eq) - eq - 10);
    for (size_t at; (at = s.find(installed)) != std::string::npos;)
      s.replace(at, installed.size(), liwod_.string());
    const std::string name = unit == "liwod@.service" ? "liwod@rav4.service" : unit;
    std::ofstream(dir_ / name) << s;
    const RunResult r = run("cd " + dir_.string() + " && systemd-analyze verify ./" + name);
    EXPECT_EQ(r.exit_code, 0) << name << ":\n" << r.output;
    EXPECT_EQ(r.output.find("Unknown key"), std::string::npos) << r.output;
  }
}

}  // namespace
