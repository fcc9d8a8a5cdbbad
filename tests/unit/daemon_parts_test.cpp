// Small daemon parts in one thread: latency percentiles, the status line, watchdog pacing, ROS time and
// odometry conversions, the sweep channel's overflow policy, and synchronous signal waiting.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <liwo/daemon/dds_topics.hpp>
#include <liwo/daemon/notifier.hpp>
#include <liwo/daemon/queues.hpp>
#include <liwo/daemon/signals.hpp>
#include <liwo/daemon/status.hpp>
#include <string>
#include <vector>

namespace {

using namespace liwo::daemon;
using namespace std::chrono_literals;

TEST(DaemonLatencyWindow, NearestRankPercentiles) {
  LatencyWindow w(1000);
  EXPECT_EQ(w.percentile(50), 0.0);         // empty
  for (int i = 100; i >= 1; --i) w.add(i);  // 1..100 in reverse order
  EXPECT_EQ(w.size(), 100u);
  EXPECT_DOUBLE_EQ(w.percentile(50), 50.0);
  EXPECT_DOUBLE_EQ(w.percentile(95), 95.0);
  EXPECT_DOUBLE_EQ(w.percentile(99), 99.0);
  EXPECT_DOUBLE_EQ(w.percentile(100), 100.0);
  EXPECT_DOUBLE_EQ(w.percentile(0), 1.0);
  EXPECT_DOUBLE_EQ(w.max(), 100.0);
  w.reset();
  EXPECT_EQ(w.size(), 0u);
  EXPECT_EQ(w.max(), 0.0);
}

TEST(DaemonLatencyWindow, KeepsTheNewestWhenFull) {
  LatencyWindow w(4);
  for (double v : {100.0, 100.0, 1.0, 2.0, 3.0, 4.0}) w.add(v);
  EXPECT_EQ(w.size(), 4u);
  EXPECT_DOUBLE_EQ(w.percentile(100), 4.0);  // the two 100 ms samples were replaced
  EXPECT_DOUBLE_EQ(w.max(), 100.0);          // but the period's max remembers them
}

TEST(DaemonStatusLine, NamesStateRatesAndOverflows) {
  StatusReport r;
  r.state = EstimatorState::kDegraded;
  r.mode = Mode::kLiwo;
  r.sensors = {{"lidar", 10.0, 100, 0, 0, 4}, {"imu", 400.0, 4000, 0, 1, 8192}};
  r.latency_p50_ms = 12.5;
  r.imu_overflows = 3;
  r.message = "no wheel data";
  const std::string line = statusLine(r);
  EXPECT_NE(line.find("degraded (liwo)"), std::string::npos) << line;
  EXPECT_NE(line.find("lidar 10.0 Hz"), std::string::npos) << line;
  EXPECT_NE(line.find("imu 400.0 Hz"), std::string::npos) << line;
  EXPECT_NE(line.find("p50 12.5"), std::string::npos) << line;
  EXPECT_NE(line.find("QUEUE OVERFLOW imu 3"), std::string::npos) << line;
  EXPECT_NE(line.find("no wheel data"), std::string::npos) << line;
}

TEST(DaemonWatchdog, PingsAtTwiceTheRequiredRate) {
  Watchdog wd(1'000'000'000);  // WatchdogSec=1
  EXPECT_TRUE(wd.enabled());
  EXPECT_TRUE(wd.due(5'000'000'000));  // first iteration pings at once
  EXPECT_FALSE(wd.due(5'100'000'000));
  EXPECT_FALSE(wd.due(5'499'999'999));
  EXPECT_TRUE(wd.due(5'500'000'000));
  EXPECT_FALSE(wd.due(5'600'000'000));
  EXPECT_TRUE(wd.due(7'000'000'000));  // after a long gap, the next iteration pings
}

TEST(DaemonWatchdog, DisabledNeverPings) {
  Watchdog wd(0);
  EXPECT_FALSE(wd.enabled());
  for (int64_t t = 1; t < 10'000'000'000; t += 1'000'000'000) EXPECT_FALSE(wd.due(t));
}

TEST(DaemonNotifier, SendsSdNotifyLines) {
  std::vector<std::string> sent;
  Notifier n([&](std::string_view m) { sent.emplace_back(m); }, 2'000'000'000);
  n.ready();
  n.status("tracking");
  n.watchdog();
  n.stopping();
  EXPECT_EQ(sent, (std::vector<std::string>{"READY=1", "STATUS=tracking", "WATCHDOG=1", "STOPPING=1"}));
  EXPECT_EQ(n.watchdogIntervalNs(), 2'000'000'000);
}

TEST(DaemonRosTime, FloorsSecondsSoNanosecIsInRange) {
  const auto a = toRosTime(1'500'000'001);
  EXPECT_EQ(a.sec_, 1);
  EXPECT_EQ(a.nanosec_, 500'000'001u);
  const auto b = toRosTime(-1);
  EXPECT_EQ(b.sec_, -1);
  EXPECT_EQ(b.nanosec_, 999'999'999u);
  EXPECT_EQ(fromRosTime(b), -1);
  EXPECT_EQ(fromRosTime(toRosTime(1'700'000'000'123'456'789)), 1'700'000'000'123'456'789);
}

TEST(DaemonToOdometry, TwistIsInTheBodyFrame) {
  liwo::NavState x;
  x.t_ns = 42;
  x.p = {1, 2, 3};
  x.q = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));  // body x = world y
  x.v = {0, 5, 0};                                                                  // moving along world y
  x.bg = {0, 0, 0.01};
  const OdometryOut o = toOdometry(x, {0, 0, 0.11});
  EXPECT_EQ(o.t_ns, 42);
  EXPECT_NEAR((o.v_body_mps - Eigen::Vector3d(5, 0, 0)).norm(), 0.0, 1e-12);  // forward in the body
  EXPECT_NEAR((o.w_body_radps - Eigen::Vector3d(0, 0, 0.1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((o.p - x.p).norm(), 0.0, 1e-12);
}

TEST(DaemonTopicTable, TypesCarryRos2DdsNames) {
  EXPECT_STREQ(topicDescriptor(TopicKind::kOdometry)->m_typename, "nav_msgs::msg::dds_::Odometry_");
  EXPECT_STREQ(topicDescriptor(TopicKind::kPose)->m_typename, "geometry_msgs::msg::dds_::PoseStamped_");
  EXPECT_STREQ(topicDescriptor(TopicKind::kStatus)->m_typename, "liwo::msg::Status");
}

TEST(DaemonTopicTable, QosIsAsDocumented) {
  struct Want {
    TopicKind kind;
    dds_reliability_kind_t rel;
    int32_t depth;
    dds_durability_kind_t dur;
  };
  for (const Want& w : {Want{TopicKind::kOdometry, DDS_RELIABILITY_RELIABLE, 10, DDS_DURABILITY_VOLATILE},
                        Want{TopicKind::kPose, DDS_RELIABILITY_BEST_EFFORT, 1, DDS_DURABILITY_VOLATILE},
                        Want{TopicKind::kStatus, DDS_RELIABILITY_RELIABLE, 1, DDS_DURABILITY_TRANSIENT_LOCAL}}) {
    dds_qos_t* q = createTopicQos(w.kind);
    dds_reliability_kind_t rel{};
    dds_history_kind_t hist{};
    int32_t depth = 0;
    dds_durability_kind_t dur{};
    ASSERT_TRUE(dds_qget_reliability(q, &rel, nullptr));
    ASSERT_TRUE(dds_qget_history(q, &hist, &depth));
    ASSERT_TRUE(dds_qget_durability(q, &dur));
    EXPECT_EQ(rel, w.rel) << topicKindName(w.kind);
    EXPECT_EQ(hist, DDS_HISTORY_KEEP_LAST) << topicKindName(w.kind);
    EXPECT_EQ(depth, w.depth) << topicKindName(w.kind);
    EXPECT_EQ(dur, w.dur) << topicKindName(w.kind);
    dds_delete_qos(q);
  }
}

// Fills and commits one sweep with sequence number `seq`.
bool send(SweepChannel& ch, uint64_t seq) {
  SweepSlot* s = ch.acquire();
  if (s == nullptr) return false;
  s->sweep.seq = seq;
  s->sweep.points.resize(3);
  return ch.commit(s);
}

TEST(DaemonSweepChannel, ConsumerDropsTheOldestBeyondTheBacklog) {
  std::atomic<uint64_t> dropped{0};
  SweepChannel ch(4, 1, 16, dropped);
  for (uint64_t i = 1; i <= 3; ++i) ASSERT_TRUE(send(ch, i));
  SweepSlot* s = ch.take(0us);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->sweep.seq, 3u);  // 1 and 2 were stale
  EXPECT_EQ(dropped.load(), 2u);
  ch.recycle(s);
  EXPECT_EQ(ch.take(0us), nullptr);
}

TEST(DaemonSweepChannel, BacklogOfTwoKeepsTheTwoNewestInOrder) {
  std::atomic<uint64_t> dropped{0};
  SweepChannel ch(4, 2, 16, dropped);
  for (uint64_t i = 1; i <= 4; ++i) ASSERT_TRUE(send(ch, i));
  SweepSlot* a = ch.take(0us);
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->sweep.seq, 3u);
  ch.recycle(a);
  SweepSlot* b = ch.take(0us);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->sweep.seq, 4u);
  ch.recycle(b);
  EXPECT_EQ(dropped.load(), 2u);
}

TEST(DaemonSweepChannel, FullQueueCountsTheDropAndKeepsBuffers) {
  std::atomic<uint64_t> dropped{0};
  SweepChannel ch(2, 2, 16, dropped);
  EXPECT_TRUE(send(ch, 1));
  EXPECT_TRUE(send(ch, 2));
  EXPECT_FALSE(send(ch, 3));  // consumer stalled: queue full
  EXPECT_EQ(dropped.load(), 1u);
  EXPECT_EQ(ch.depth(), 2u);
  // The rejected buffer went back to the producer: it can keep acquiring without allocation.
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(send(ch, 10 + i));
  EXPECT_EQ(dropped.load(), 11u);
  SweepSlot* s = ch.take(0us);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->sweep.seq, 1u);
  EXPECT_TRUE(s->sweep.points.capacity() >= 16u);
}

TEST(DaemonSweepChannel, AcquireReturnsClearedBuffersAndNullWhenAllInFlight) {
  std::atomic<uint64_t> dropped{0};
  SweepChannel ch(1, 1, 8, dropped);  // 3 buffers: 1 queued + 1 filling + 1 processing
  SweepSlot* a = ch.acquire();
  a->sweep.points.resize(5);
  a->received_ns = 7;
  ASSERT_TRUE(ch.commit(a));
  SweepSlot* taken = ch.take(0us);
  ASSERT_EQ(taken, a);
  SweepSlot* b = ch.acquire();
  SweepSlot* c = ch.acquire();
  ASSERT_NE(b, nullptr);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(ch.acquire(), nullptr);  // all three in flight
  EXPECT_EQ(dropped.load(), 1u);
  ch.recycle(taken);
  SweepSlot* again = ch.acquire();
  ASSERT_EQ(again, a);
  EXPECT_TRUE(again->sweep.points.empty());
  EXPECT_EQ(again->received_ns, 0);
}

TEST(DaemonSampleQueue, FullQueueRefusesInsteadOfDropping) {
  SampleQueue<liwo::ImuSample> q(3);
  liwo::ImuSample s;
  for (int i = 0; i < 3; ++i) {
    s.t_ns = i;
    EXPECT_TRUE(q.push(s));
  }
  s.t_ns = 99;
  EXPECT_FALSE(q.push(s));
  EXPECT_EQ(q.depth(), 3u);
  liwo::ImuSample out;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(q.pop(out));
    EXPECT_EQ(out.t_ns, i);  // the queued ones are intact and in order
  }
  EXPECT_FALSE(q.popFor(out, 1ms));
}

TEST(DaemonSignalWaiter, ReceivesSignalsSynchronouslyAndTimesOut) {
  SignalWaiter w;
  EXPECT_EQ(w.wait(10ms), 0);
  ASSERT_EQ(kill(getpid(), SIGUSR1), 0);  // blocked: stays pending instead of killing the process
  EXPECT_EQ(w.wait(1000ms), SIGUSR1);
  ASSERT_EQ(kill(getpid(), SIGTERM), 0);
  const int sig = w.wait(1000ms);
  EXPECT_EQ(sig, SIGTERM);
  EXPECT_TRUE(SignalWaiter::isShutdown(sig));
  EXPECT_FALSE(SignalWaiter::isShutdown(SIGHUP));
}

}  // namespace
