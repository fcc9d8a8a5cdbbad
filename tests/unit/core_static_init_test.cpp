#include <gtest/gtest.h>

#include <random>

#include "liwo/core/so3.hpp"
#include "liwo/core/static_init.hpp"

namespace liwo {
namespace {

constexpr int64_t kMs = 1'000'000;

struct Truth {
  Eigen::Matrix3d R = (Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitY()) *  // pitch
                       Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitX()))  // roll
                          .toRotationMatrix();
  Eigen::Vector3d bg{0.01, -0.006, 0.003};
  double ba_along = 0.06;  // m/s^2 along the measured gravity direction
  double g = 9.80665;
  Eigen::Vector3d up_imu() const { return R.transpose() * Eigen::Vector3d::UnitZ(); }
};

// 200 Hz samples: `moving_s` of shaking, then standstill with white noise.
std::vector<ImuSample> makeImu(const Truth& tr, double moving_s, double still_s, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n;
  std::vector<ImuSample> out;
  const int64_t step = 5 * kMs;
  for (int64_t t = 0; t < static_cast<int64_t>((moving_s + still_s) * 1e9); t += step) {
    const double ts = 1e-9 * static_cast<double>(t);
    ImuSample s;
    s.t_ns = t;
    s.acc_mps2 = tr.up_imu() * (tr.g + tr.ba_along) + 0.01 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.gyro_radps = tr.bg + 0.001 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    if (ts < moving_s) {
      s.acc_mps2 += Eigen::Vector3d(1.5 * std::sin(7 * ts), 0.8 * std::cos(5 * ts), 0.3 * std::sin(11 * ts));
      s.gyro_radps += Eigen::Vector3d(0.2 * std::sin(3 * ts), 0.0, 0.3 * std::cos(2 * ts));
    }
    out.push_back(s);
  }
  return out;
}

TEST(StaticInit, WaitsForMotionToEndThenEstimatesTiltAndBiases) {
  const Truth tr;
  StaticInitializer init;
  EXPECT_EQ(init.status(), StaticInitStatus::kWaitingForStandstill);
  bool saw_waiting_moving = false, saw_collecting = false;
  int64_t done_at = -1;
  for (const ImuSample& s : makeImu(tr, 2.0, 3.0, 1)) {
    init.addImu(s);
    if (init.status() == StaticInitStatus::kWaitingForStandstill && init.reason().starts_with("moving")) {
      saw_waiting_moving = true;
    }
    if (init.status() == StaticInitStatus::kCollecting) saw_collecting = true;
    if (init.status() == StaticInitStatus::kDone && done_at < 0) done_at = s.t_ns;
  }
  EXPECT_TRUE(saw_waiting_moving);
  EXPECT_TRUE(saw_collecting);
  ASSERT_EQ(init.status(), StaticInitStatus::kDone) << init.reason();
  // Not before the motion has slid out of a full 1 s window.
  EXPECT_GE(done_at, 2'900 * kMs);
  EXPECT_LE(done_at, 3'100 * kMs);
  const StaticInitResult& r = *init.result();
  EXPECT_EQ(r.state.t_ns, done_at);
  const Eigen::Matrix3d R = r.state.q.toRotationMatrix();
  EXPECT_LT(so3::log(tr.R.transpose() * R).norm(), 2e-4);
  EXPECT_NEAR(std::atan2(R(1, 0), R(0, 0)), 0.0, 1e-12);  // yaw 0
  EXPECT_LT((r.state.bg - tr.bg).norm(), 3e-4);
  EXPECT_NEAR(r.state.ba.dot(tr.up_imu()), tr.ba_along, 3e-3);
  EXPECT_LT((r.state.ba - r.state.ba.dot(tr.up_imu()) * tr.up_imu()).norm(), 1e-3);
  EXPECT_EQ(r.state.v.norm(), 0.0);
  EXPECT_TRUE(r.gravity_w.isApprox(Eigen::Vector3d(0, 0, -tr.g)));
  // Measurement model closes: R^T (-g_w) + ba = mean specific force.
  EXPECT_LT((R.transpose() * -r.gravity_w + r.state.ba - tr.up_imu() * (tr.g + tr.ba_along)).norm(), 3e-3);
}

TEST(StaticInit, GravityFromNormPutsAlongGravityBiasIntoG) {
  const Truth tr;
  StaticInitConfig cfg;
  cfg.gravity_from_norm = true;
  StaticInitializer init(cfg);
  for (const ImuSample& s : makeImu(tr, 0.0, 1.5, 2)) init.addImu(s);
  ASSERT_EQ(init.status(), StaticInitStatus::kDone);
  EXPECT_EQ(init.result()->state.ba.norm(), 0.0);
  EXPECT_NEAR(-init.result()->gravity_w.z(), tr.g + tr.ba_along, 3e-3);
}

TEST(StaticInit, RollingWheelsOnASmoothRoadAreNotStandstill) {
  const Truth tr;
  StaticInitializer init;
  for (const ImuSample& s : makeImu(tr, 0.0, 3.0, 3)) {
    if (s.t_ns % (10 * kMs) == 0) init.addWheel({s.t_ns, 2.0, 2.0});  // cruise at constant speed
    init.addImu(s);
  }
  EXPECT_EQ(init.status(), StaticInitStatus::kWaitingForStandstill);
  EXPECT_NE(init.reason().find("wheel"), std::string::npos) << init.reason();
  EXPECT_FALSE(init.result().has_value());
}

TEST(StaticInit, SteadyTurnIsNotMistakenForGyroBias) {
  Truth tr;
  tr.bg = Eigen::Vector3d(0, 0, 0.3);  // constant yaw rate, no vibration
  StaticInitializer init;
  for (const ImuSample& s : makeImu(tr, 0.0, 2.0, 4)) init.addImu(s);
  EXPECT_EQ(init.status(), StaticInitStatus::kWaitingForStandstill);
  EXPECT_NE(init.reason().find("mean gyro"), std::string::npos) << init.reason();
}

TEST(StaticInit, StandingWheelsAndBadSamplesAreHandled) {
  const Truth tr;
  StaticInitializer init;
  int i = 0;
  for (const ImuSample& s : makeImu(tr, 0.0, 1.5, 5)) {
    if (s.t_ns % (10 * kMs) == 0) init.addWheel({s.t_ns, 0.0, 0.0});
    init.addImu(s);
    if (++i == 20) {
      init.addImu(s);  // duplicate time
      ImuSample bad = s;
      bad.t_ns += 1;
      bad.gyro_radps.x() = std::numeric_limits<double>::infinity();
      init.addImu(bad);
    }
  }
  EXPECT_EQ(init.rejectedSamples(), 2);
  ASSERT_EQ(init.status(), StaticInitStatus::kDone) << init.reason();
  EXPECT_GT(init.result()->wheel_samples, 50);
  EXPECT_TRUE(init.reason().empty());
}

// A restart while driving (liwo): a steady drive straight ahead at 8 m/s, gently accelerating, IMU tilted, wheels
// from 96-tick encoders at 50 Hz (quantised like real pulse counters). With allow_moving the initialiser starts at
// once with the wheels' velocity and the tilt from the specific force less the vehicle's acceleration.
struct Drive {
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
};
Drive makeDrive(const Truth& tr, double speed0, double acc, double gyro_z, double seconds, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n;
  Drive d;
  for (int64_t t = 0; t < static_cast<int64_t>(seconds * 1e9); t += 5 * kMs) {
    ImuSample s;
    s.t_ns = t;
    // IMU frame = vehicle frame up to the tilt tr.R: forward acceleration in the body, gravity through the tilt.
    s.acc_mps2 = tr.up_imu() * (tr.g + tr.ba_along) + Eigen::Vector3d(acc, 0.0, 0.0) +
                 0.01 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.gyro_radps = tr.bg + Eigen::Vector3d(0.0, 0.0, gyro_z) + 0.001 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    d.imu.push_back(s);
  }
  const double tick_m = 3.14159265358979 * 0.65 / 96.0;
  int64_t prev_ticks = 0;
  for (int64_t t = 0; t < static_cast<int64_t>(seconds * 1e9); t += 20 * kMs) {
    const double ts = 1e-9 * static_cast<double>(t);
    const auto ticks = static_cast<int64_t>(std::floor((speed0 * ts + 0.5 * acc * ts * ts) / tick_m));
    if (t > 0) {
      const double v = static_cast<double>(ticks - prev_ticks) * tick_m / 0.02;
      d.wheel.push_back({t, v, v});
    }
    prev_ticks = ticks;
  }
  return d;
}

StaticInitializer feed(const StaticInitConfig& cfg, const Drive& d) {
  StaticInitializer init(cfg);
  size_t w = 0;
  for (const ImuSample& s : d.imu) {
    while (w < d.wheel.size() && d.wheel[w].t_ns <= s.t_ns) init.addWheel(d.wheel[w++]);
    init.addImu(s);
  }
  return init;
}

TEST(StaticInit, MovingStartTakesTheWheelsVelocityAndTheTilt) {
  Truth tr;
  tr.bg = Eigen::Vector3d(0.004, -0.002, 0.001);
  const double acc = 0.3;
  const Drive d = makeDrive(tr, 8.0, acc, 0.0, 1.5, 5);
  StaticInitConfig cfg;
  cfg.allow_moving = true;
  const StaticInitializer init = feed(cfg, d);
  ASSERT_EQ(init.status(), StaticInitStatus::kDone) << init.reason();
  const StaticInitResult& r = *init.result();
  EXPECT_TRUE(r.moving);
  // Done as soon as a full window was seen (1 s), not waiting for a standstill.
  EXPECT_LE(r.state.t_ns, 1'050 * kMs);
  const double t_s = 1e-9 * static_cast<double>(r.state.t_ns);
  const Eigen::Matrix3d R = r.state.q.toRotationMatrix();
  // Velocity: the wheels' speed at that time along the vehicle's axis (in the gravity-aligned world frame).
  EXPECT_NEAR((R.transpose() * r.state.v).x(), 8.0 + acc * t_s, 0.05);
  EXPECT_LT((R.transpose() * r.state.v).tail<2>().norm(), 1e-9);
  // Tilt within what the encoder quantisation allows over a 1 s window (about 0.17 m/s^2 of acceleration error
  // at worst, 17 mrad); without the acceleration correction it would be off by acc / g = 31 mrad.
  EXPECT_LT(so3::log(tr.R.transpose() * R).norm(), 0.012);
  EXPECT_LT((r.state.bg - tr.bg).norm(), 3e-4);
}

TEST(StaticInit, MovingStartOnlyWhenAllowedAndSteadyStraight) {
  Truth tr;
  tr.bg = Eigen::Vector3d(0.004, -0.002, 0.001);
  StaticInitConfig cfg;
  // Not allowed (lio / the default): the rolling wheels keep it waiting.
  const StaticInitializer off = feed(cfg, makeDrive(tr, 8.0, 0.3, 0.0, 2.0, 6));
  EXPECT_EQ(off.status(), StaticInitStatus::kWaitingForStandstill);
  cfg.allow_moving = true;
  // A gentle curve (0.05 rad/s): the gyro's mean is not its bias; wait.
  const StaticInitializer curve = feed(cfg, makeDrive(tr, 8.0, 0.0, 0.05, 2.0, 7));
  EXPECT_EQ(curve.status(), StaticInitStatus::kWaitingForStandstill) << curve.reason();
  // Braking hard (-2 m/s^2): not a steady drive (the IMU test rejects it first, or the wheels do).
  const StaticInitializer brake = feed(cfg, makeDrive(tr, 8.0, -2.0, 0.0, 2.0, 8));
  EXPECT_NE(brake.status(), StaticInitStatus::kDone) << brake.reason();
  // Creeping (0.5 m/s, below min_moving_speed_mps): neither standstill nor a drive.
  const StaticInitializer creep = feed(cfg, makeDrive(tr, 0.5, 0.0, 0.0, 2.0, 9));
  EXPECT_EQ(creep.status(), StaticInitStatus::kWaitingForStandstill) << creep.reason();
}

}  // namespace
}  // namespace liwo
