// UdpReceiver / UdpSender over loopback only (127.0.0.1, and 127.0.0.2 as a foreign sender): bursts, source
// filtering, kernel timestamps, oversized/runt/kernel-drop counters, interrupt and timeout, IMU datagrams end to
// end.
#include <gtest/gtest.h>
#include <netinet/in.h>

#include <atomic>
#include <chrono>
#include <ctime>
#include <stdexcept>
#include <system_error>
#include <thread>

#include "liwo/drivers/imu_datagram.hpp"
#include "liwo/drivers/udp_receiver.hpp"

namespace liwo {
namespace {

int64_t realtimeNs() {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::vector<uint8_t> payload(uint32_t i, size_t n = 32) {
  std::vector<uint8_t> p(n);
  for (size_t k = 0; k < n; ++k) p[k] = static_cast<uint8_t>(i + k);
  p[0] = static_cast<uint8_t>(i);
  p[1] = static_cast<uint8_t>(i >> 8);
  return p;
}

uint32_t idOf(std::span<const uint8_t> b) {
  return b[0] | (static_cast<uint32_t>(b[1]) << 8);
}

// Receives until `want` datagrams arrived or nothing came for 500 ms; collects ids and kernel times.
size_t drain(UdpReceiver& rx, size_t want, std::vector<uint32_t>* ids = nullptr,
             std::vector<int64_t>* t = nullptr) {
  size_t got = 0;
  while (got < want) {
    const auto batch = rx.receive(500);
    if (batch.empty()) break;
    for (const auto& d : batch) {
      if (ids) ids->push_back(idOf(d.bytes));
      if (t) t->push_back(d.kernel_t_ns);
    }
    got += batch.size();
  }
  return got;
}

UdpReceiverConfig loopback() {
  UdpReceiverConfig c;
  c.bind_address = "127.0.0.1";
  c.port = 0;
  return c;
}

TEST(UdpReceiver, BindsAndReportsGrantedBuffer) {
  UdpReceiverConfig c = loopback();
  c.rcvbuf_bytes = 1 << 20;
  UdpReceiver rx(c);
  EXPECT_GT(rx.port(), 0);
  // Linux reports twice the request (bookkeeping overhead) when granted, less when capped by rmem_max.
  EXPECT_GT(rx.rcvbufBytes(), 0);
  EXPECT_LE(rx.rcvbufBytes(), 2 * c.rcvbuf_bytes);
  EXPECT_GE(rx.fd(), 0);
}

TEST(UdpReceiver, RejectsBadConfig) {
  UdpReceiverConfig c = loopback();
  c.bind_address = "localhost";  // names are not resolved
  EXPECT_THROW(UdpReceiver{c}, std::invalid_argument);
  c = loopback();
  c.allowed_source = "::1";  // IPv6 filter on an IPv4 socket
  EXPECT_THROW(UdpReceiver{c}, std::invalid_argument);
  c = loopback();
  c.batch = 0;
  EXPECT_THROW(UdpReceiver{c}, std::invalid_argument);
  UdpReceiver first(loopback());
  c = loopback();
  c.port = first.port();  // already in use
  EXPECT_THROW(UdpReceiver{c}, std::system_error);
}

TEST(UdpReceiver, BurstArrivesCompleteInOrderWithMonotonicTimestamps) {
  UdpReceiverConfig c = loopback();
  c.batch = 16;
  UdpReceiver rx(c);
  UdpSender tx("127.0.0.1", rx.port());
  const int64_t before_ns = realtimeNs();
  constexpr uint32_t kN = 500;
  std::vector<std::vector<uint8_t>> burst;
  for (uint32_t i = 0; i < kN; ++i) burst.push_back(payload(i));
  ASSERT_EQ(tx.sendMany(burst), kN);
  EXPECT_EQ(tx.sent(), kN);

  std::vector<uint32_t> ids;
  std::vector<int64_t> t;
  EXPECT_EQ(drain(rx, kN, &ids, &t), kN);
  const int64_t after_ns = realtimeNs();
  ASSERT_EQ(ids.size(), kN);
  for (uint32_t i = 0; i < kN; ++i) EXPECT_EQ(ids[i], i);
  for (size_t i = 0; i < t.size(); ++i) {
    ASSERT_GT(t[i], 0) << "no kernel timestamp on datagram " << i;
    EXPECT_GE(t[i], before_ns - 1'000'000);  // 1 ms slack: kernel and user clock reads differ in granularity
    EXPECT_LE(t[i], after_ns);
    if (i > 0) {
      EXPECT_GE(t[i], t[i - 1]) << "kernel timestamps went backwards at " << i;
    }
  }
  const auto& st = rx.stats();
  EXPECT_EQ(st.datagrams, kN);
  EXPECT_EQ(st.bytes, kN * 32u);
  EXPECT_GE(st.batches, (kN + c.batch - 1) / c.batch);  // never more than `batch` per call
  EXPECT_EQ(st.no_timestamp + st.oversized + st.wrong_source + st.malformed + st.kernel_drops + st.errors, 0u);
}

TEST(UdpReceiver, DatagramsFromOtherSourcesAreDroppedAndCounted) {
  UdpReceiverConfig c = loopback();
  c.allowed_source = "127.0.0.1";
  UdpReceiver rx(c);
  UdpSender good("127.0.0.1", rx.port(), "127.0.0.1");
  UdpSender foreign("127.0.0.1", rx.port(), "127.0.0.2");  // all of 127.0.0.0/8 is loopback
  for (uint32_t i = 0; i < 20; ++i) {
    ASSERT_TRUE(good.send(payload(i)));
    ASSERT_TRUE(foreign.send(payload(1000 + i)));
  }
  std::vector<uint32_t> ids;
  drain(rx, 20, &ids);
  drain(rx, 1);  // make sure nothing else is pending
  ASSERT_EQ(ids.size(), 20u);
  for (uint32_t i = 0; i < 20; ++i) EXPECT_EQ(ids[i], i);
  EXPECT_EQ(rx.stats().wrong_source, 20u);
  EXPECT_EQ(rx.stats().datagrams, 20u);
}

TEST(UdpReceiver, SourceAddressReported) {
  UdpReceiver rx(loopback());
  UdpSender tx("127.0.0.1", rx.port(), "127.0.0.2");
  ASSERT_TRUE(tx.send(payload(1)));
  const auto batch = rx.receive(2000);
  ASSERT_EQ(batch.size(), 1u);
  const std::string from = formatAddress(batch[0].source);
  EXPECT_EQ(from.rfind("127.0.0.2:", 0), 0u) << from;
}

TEST(UdpReceiver, OversizedAndRuntDatagramsDroppedAndCounted) {
  UdpReceiverConfig c = loopback();
  c.max_datagram_bytes = 64;
  c.min_datagram_bytes = 8;
  UdpReceiver rx(c);
  UdpSender tx("127.0.0.1", rx.port());
  ASSERT_TRUE(tx.send(payload(1, 64)));  // exactly the maximum: fine
  ASSERT_TRUE(tx.send(payload(2, 65)));  // one byte too many
  ASSERT_TRUE(tx.send(payload(3, 1400)));
  ASSERT_TRUE(tx.send(payload(4, 7)));  // runt
  ASSERT_TRUE(tx.send(payload(5, 8)));
  std::vector<uint32_t> ids;
  drain(rx, 2, &ids);
  drain(rx, 1);
  EXPECT_EQ(ids, (std::vector<uint32_t>{1, 5}));
  EXPECT_EQ(rx.stats().oversized, 2u);
  EXPECT_EQ(rx.stats().malformed, 1u);
  rx.countMalformed();  // a consumer's decoder found one more
  EXPECT_EQ(rx.stats().malformed, 2u);
}

TEST(UdpReceiver, KernelDropsCountedWhenBufferOverflows) {
  UdpReceiverConfig c = loopback();
  c.rcvbuf_bytes = 1;  // the kernel's minimum: a few datagrams fit
  UdpReceiver rx(c);
  UdpSender tx("127.0.0.1", rx.port());
  constexpr uint32_t kBurst = 300;
  for (uint32_t i = 0; i < kBurst; ++i) ASSERT_TRUE(tx.send(payload(i, 512)));
  const size_t first = drain(rx, kBurst);
  // Every drop was at the burst's end, so no later datagram carried the count (SO_RXQ_OVFL): draining finds it.
  (void)rx.receive(50);
  EXPECT_LT(first, kBurst);
  EXPECT_GT(rx.stats().kernel_drops, 0u);
  EXPECT_EQ(rx.stats().datagrams + rx.stats().kernel_drops, kBurst);
  // A later datagram carries the same cumulative count again: it must not be counted twice.
  ASSERT_TRUE(tx.send(payload(kBurst, 512)));
  EXPECT_EQ(drain(rx, 1), 1u);
  EXPECT_EQ(rx.stats().datagrams + rx.stats().kernel_drops, kBurst + 1u);
}

TEST(UdpReceiver, TimeoutReturnsEmpty) {
  UdpReceiver rx(loopback());
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(rx.receive(50).empty());
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(45));
  EXPECT_EQ(rx.stats().errors, 0u);
}

TEST(UdpReceiver, InterruptStopsAReceivingThread) {
  UdpReceiver rx(loopback());
  std::atomic<bool> stop{false};
  std::atomic<bool> started{false};
  std::atomic<int> empty_returns{0};
  std::thread worker([&] {
    started.store(true);
    while (!stop.load())
      if (rx.receive(-1).empty()) empty_returns.fetch_add(1);  // blocks until data or interrupt()
  });
  while (!started.load()) std::this_thread::yield();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // most likely blocked in poll by now
  stop.store(true);
  rx.interrupt();
  worker.join();  // hangs (and ctest times out) if interrupt() did not wake it
  EXPECT_EQ(empty_returns.load(), 1);
  EXPECT_EQ(rx.stats().datagrams, 0u);
}

TEST(UdpReceiver, InterruptBeforeReceiveIsNotLost) {
  UdpReceiver rx(loopback());
  rx.interrupt();
  EXPECT_TRUE(rx.receive(-1).empty());  // returns at once instead of blocking forever
}

TEST(UdpReceiver, MovedReceiverKeepsWorking) {
  UdpReceiver a(loopback());
  const uint16_t port = a.port();
  UdpReceiver b(std::move(a));
  UdpSender tx("127.0.0.1", port);
  ASSERT_TRUE(tx.send(payload(7)));
  const auto batch = b.receive(2000);
  ASSERT_EQ(batch.size(), 1u);
  EXPECT_EQ(idOf(batch[0].bytes), 7u);
}

TEST(UdpReceiver, ImuDatagramsEndToEnd) {
  UdpReceiver rx(loopback());
  UdpSender tx("127.0.0.1", rx.port());
  ImuStream stream;
  for (uint32_t i = 0; i < 100; ++i) {
    if (i == 50) continue;  // one lost on the "wire"
    ImuDatagram d;
    d.seq = i;
    d.t_ns = 5'000'000 * static_cast<int64_t>(i);
    d.acc_mps2 = {0.f, 0.f, 9.81f};
    ASSERT_TRUE(tx.send(encodeImuDatagram(d)));
  }
  const uint8_t junk[] = {'L', 'I', 'W', 'I', 9, 9, 9, 9, 9, 9};
  ASSERT_TRUE(tx.send(junk));
  int samples = 0;
  for (int rounds = 0; rounds < 100 && stream.stats().received < 100; ++rounds)
    for (const auto& d : rx.receive(500)) {
      const uint64_t malformed_before = stream.stats().malformed;
      if (stream.push(d.bytes)) ++samples;
      if (stream.stats().malformed != malformed_before) rx.countMalformed();
    }
  EXPECT_EQ(samples, 99);
  EXPECT_EQ(stream.stats().lost, 1u);
  EXPECT_EQ(stream.stats().decodeErrors(ImuDecodeError::BadVersion), 1u);
  EXPECT_EQ(rx.stats().malformed, 1u);
}

}  // namespace
}  // namespace liwo
