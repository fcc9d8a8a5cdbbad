// SocketCAN without a CAN kernel: opening must fail with a clear SocketCanError, never crash. The pure parts
// (error-frame reports, FD length padding) are checked here too; the real socket is tested in tests/vm.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>

#include "liwo/drivers/socketcan.hpp"

namespace liwo {
namespace {

bool kernelHasCan() {
  const int fd = ::socket(29 /* AF_CAN */, SOCK_RAW, 1 /* CAN_RAW */);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

TEST(SocketCan, OpeningFailsWithAClearErrorWhereTheKernelHasNoCan) {
  SocketCanConfig cfg;
  cfg.iface = "liwonocan0";  // never exists, so hosts with CAN give ENODEV instead
  try {
    SocketCan can(cfg);
    FAIL() << "opened a CAN socket on a nonexistent interface";
  } catch (const SocketCanError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("liwonocan0"), std::string::npos) << what;
    if (kernelHasCan()) {
      EXPECT_EQ(e.code(), ENODEV) << what;
      EXPECT_NE(what.find("no such network interface"), std::string::npos) << what;
    } else {
      EXPECT_EQ(e.code(), EAFNOSUPPORT) << what;
      EXPECT_NE(what.find("no CAN support"), std::string::npos) << what;
      EXPECT_NE(what.find("modprobe"), std::string::npos) << what;
    }
  }
}

TEST(SocketCan, RejectsBadInterfaceNamesBeforeTouchingTheKernel) {
  for (const char* name : {"", "a_name_longer_than_15"}) {
    SocketCanConfig cfg;
    cfg.iface = name;
    try {
      SocketCan can(cfg);
      ADD_FAILURE() << "accepted '" << name << "'";
    } catch (const SocketCanError& e) {
      EXPECT_EQ(e.code(), EINVAL);
    }
  }
}

TEST(SocketCan, DescribesErrorFrames) {
  CanFrame f;
  f.error = true;
  f.len = 8;
  f.id = 0x40 | 0x04;       // CAN_ERR_BUSOFF | CAN_ERR_CRTL
  f.data[1] = 0x10 | 0x20;  // rx-passive, tx-passive
  f.data[6] = 130;
  f.data[7] = 5;
  CanErrorReport r = describeCanError(f);
  EXPECT_TRUE(r.bus_off);
  EXPECT_TRUE(r.controller);
  EXPECT_FALSE(r.restarted);
  EXPECT_EQ(r.tx_error_count, 130);
  EXPECT_EQ(r.rx_error_count, 5);
  EXPECT_EQ(r.text, "bus-off; controller: rx-passive tx-passive");
  f.id = 0x100;  // CAN_ERR_RESTARTED
  r = describeCanError(f);
  EXPECT_TRUE(r.restarted);
  EXPECT_FALSE(r.bus_off);
  EXPECT_EQ(r.text, "controller restarted");
  f.id = 0x1 | 0x2 | 0x8 | 0x10 | 0x20 | 0x80;
  r = describeCanError(f);
  EXPECT_EQ(r.text, "tx timeout; lost arbitration; protocol violation; transceiver error; no ack; bus error");
  f.id = 0;
  EXPECT_EQ(describeCanError(f).text, "error frame without class");
}

TEST(SocketCan, PadsFdLengthsToValidOnes) {
  const uint8_t want[65] = {0,  1,  2,  3,  4,  5,  6,  7,  8,  12, 12, 12, 12, 16, 16, 16, 16, 20, 20, 20, 20, 24,
                            24, 24, 24, 32, 32, 32, 32, 32, 32, 32, 32, 48, 48, 48, 48, 48, 48, 48, 48, 48, 48, 48,
                            48, 48, 48, 48, 48, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64};
  for (int len = 0; len <= 64; ++len) EXPECT_EQ(canFdPaddedLength(static_cast<uint8_t>(len)), want[len]) << len;
}

}  // namespace
}  // namespace liwo
