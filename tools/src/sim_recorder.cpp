#include "liwo/tools/sim_recorder.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>

#include "liwo/drivers/candump.hpp"
#include "liwo/drivers/dbc.hpp"
#include "liwo/drivers/imu_datagram.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"
#include "liwo/drivers/wheel_decoder.hpp"
#include "liwo/tools/recording.hpp"

namespace liwo::sim {
namespace {

// Addresses written into the capture (a typical sensor LAN; nothing is sent anywhere).
constexpr pcap::Endpoint kLidarSrc{0xC0A801C9, 2368};  // 192.168.1.201
constexpr pcap::Endpoint kImuSrc{0xC0A80132, 7000};    // 192.168.1.50
constexpr uint32_t kHostIp = 0xC0A80164;               // 192.168.1.100
constexpr int kImuPort = 7000;
constexpr double kWheelStepS = 1e-3;  // wheel rotation integration step

std::string upper(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return s;
}

bool containsAny(const std::string& s, std::initializer_list<const char*> keys) {
  for (const char* k : keys)
    if (s.find(k) != std::string::npos) return true;
  return false;
}

// $GPRMC at a fixed spot shifted by the vehicle's local position (flat-earth), with the simulated UTC time.
std::string rmcSentence(int64_t t_ns, const Eigen::Vector3d& p, double speed_mps, double course_deg) {
  const int64_t sec = t_ns / 1'000'000'000;
  const int64_t days = sec / 86400, sod = sec % 86400;
  // civil date from days since 1970-01-01 (Howard Hinnant's algorithm)
  const int64_t z = days + 719468, era = z / 146097, doe = z - era * 146097;
  const int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100), mp = (5 * doy + 2) / 153;
  const int64_t d = doy - (153 * mp + 2) / 5 + 1, m = mp < 10 ? mp + 3 : mp - 9, y = yoe + era * 400 + (m <= 2);
  const double lat = 48.1 + p.y() / 111320.0,
               lon = 11.5 + p.x() / (111320.0 * std::cos(48.1 * std::numbers::pi / 180.0));
  const double lat_min = (lat - std::floor(lat)) * 60.0, lon_min = (lon - std::floor(lon)) * 60.0;
  const std::string body = fmt::format(
      "GPRMC,{:02d}{:02d}{:02d}.00,A,{:02d}{:07.4f},N,{:03d}{:07.4f},E,{:.1f},{:.1f},{:02d}{:02d}{:02d},,,A",
      sod / 3600, (sod / 60) % 60, sod % 60, static_cast<int>(lat), lat_min, static_cast<int>(lon), lon_min,
      speed_mps / 0.514444, course_deg, d, m, y % 100);
  uint8_t cs = 0;
  for (const char c : body) cs ^= static_cast<uint8_t>(c);
  return fmt::format("${}*{:02X}\r\n", body, cs);
}

void writeTransform(std::ofstream& f, const char* name, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  f << fmt::format(
      "  {}: {{translation: [{:.6f}, {:.6f}, {:.6f}], rotation_xyzw: [{:.9f}, {:.9f}, {:.9f}, {:.9f}]}}\n", name,
      T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w());
}

// The true calibration beside what the manifest tells, so that a user can see the errors.
void writeSimTruth(const std::filesystem::path& path, const SimConfig& w, const RealismDraw& d) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  const double rl = 0.5 * w.wheel.diameter_m * (1.0 + w.wheel.radius_error_left);
  const double rr = 0.5 * w.wheel.diameter_m * (1.0 + w.wheel.radius_error_right);
  f << "# liwo-sim: the true calibration of this recording and what manifest.yaml tells the estimator\n";
  f << "hard_world: " << (w.realism.enabled ? "true" : "false") << "\n";
  f << "true:\n";
  writeTransform(f, "T_imu_lidar", w.lidar.T_imu_lidar);
  writeTransform(f, "T_imu_wheel", w.wheel.T_imu_wheel);
  f << fmt::format("  track_width_m: {:.6f}\n  diameter_left_m: {:.6f}\n  diameter_right_m: {:.6f}\n",
                   w.wheel.track_width_m, 2.0 * rl, 2.0 * rr);
  f << fmt::format("  imu_clock_offset_ns: {}  # IMU stamps = true time + this\n", d.imu_clock_offset_ns);
  f << "written:\n";
  writeTransform(f, "T_imu_lidar", d.T_imu_lidar_written);
  writeTransform(f, "T_imu_wheel", d.T_imu_wheel_written);
  f << fmt::format("  track_width_m: {:.6f}\n  diameter_left_m: {:.6f}\n  diameter_right_m: {:.6f}\n",
                   d.track_width_written_m, w.wheel.diameter_m, w.wheel.diameter_m);
  f << "  imu_clock_offset_ns: 0\n";
  f << "errors:\n";
  f << fmt::format("  lidar_rotation_deg: {:.4f}\n  lidar_translation_m: {:.4f}\n", d.lidar_rotation_error_deg,
                   d.lidar_translation_error_m);
  f << fmt::format("  imu_mount_rotation_deg: {:.4f}\n  imu_mount_translation_m: {:.4f}\n",
                   d.imu_mount_rotation_error_deg, d.imu_mount_translation_error_m);
  f << fmt::format("  track_width: {:.5f}\n  radius_left: {:.5f}\n  radius_right: {:.5f}\n",
                   d.track_width_written_m / w.wheel.track_width_m - 1.0, w.wheel.radius_error_left,
                   w.wheel.radius_error_right);
  f << fmt::format("  imu_clock_offset_ms: {:.3f}\n", d.imu_clock_offset_ns * 1e-6);
  f << fmt::format("movers: {}\n", d.movers.size());
  if (!f) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace

WheelDbcNames findWheelSignals(const std::filesystem::path& dbc_path) {
  // The first message with rear-left/right pulse counters (else speeds); status and quality signals are ignored.
  const DbcDatabase db = loadDbc(dbc_path);
  for (const bool want_pulses : {true, false}) {
    for (const DbcMessage& m : db.messages) {
      WheelDbcNames n;
      for (const DbcSignal& s : m.signals) {
        const std::string u = upper(s.name);
        const bool pulse = containsAny(u, {"PULSE", "TICK", "PUL"});
        if (containsAny(u, {"STATUS", "QUALITY", "VALID", "QF"})) continue;
        if (containsAny(u, {"CHECKSUM", "CRC", "CHKSUM"}))
          n.checksum = s.name;
        else if (containsAny(u, {"COUNTER", "CNT", "ALIVE"}) && !pulse)
          n.counter = s.name;
        else if (pulse != want_pulses)
          continue;
        else if (containsAny(u, {"RL", "REAR_LEFT"}))
          n.left = s.name;
        else if (containsAny(u, {"RR", "REAR_RIGHT"}))
          n.right = s.name;
      }
      if (!n.left.empty() && !n.right.empty() && want_pulses) {
        n.message = m.name;
        return n;
      }
    }
  }
  throw std::runtime_error(
      fmt::format("{}: no message with rear-left/rear-right wheel pulse counters", dbc_path.string()));
}

SimStats runSimulation(const SimConfig& cfg, const SimOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (!(opt.duration_s > 0)) throw std::invalid_argument("duration must be > 0");
  std::filesystem::create_directories(opt.out_dir);
  SimStats stats;

  // Wheel CAN frame layout from the DBC.
  const DbcDatabase db = loadDbc(opt.dbc_path);
  const WheelDbcNames names = findWheelSignals(opt.dbc_path);
  const DbcMessage& msg = *db.message(names.message);
  const DbcSignal& sig_l = *msg.signal(names.left);
  const DbcSignal& sig_r = *msg.signal(names.right);
  const DbcSignal* sig_cnt = names.counter.empty() ? nullptr : msg.signal(names.counter);
  const DbcSignal* sig_sum = names.checksum.empty() ? nullptr : msg.signal(names.checksum);
  const uint64_t tick_modulo = uint64_t{1} << std::min<uint32_t>(sig_l.bit_length, 62);
  const std::filesystem::path dbc_copy = opt.out_dir / opt.dbc_path.filename();
  if (std::filesystem::absolute(opt.dbc_path) != std::filesystem::absolute(dbc_copy))
    std::filesystem::copy_file(opt.dbc_path, dbc_copy, std::filesystem::copy_options::overwrite_existing);

  // The hard world (if any): draws per seed, the vehicle riding on the rough ground, objects along the road.
  SimConfig world = cfg;
  RealismDraw draw = drawRealism(world, opt.seed);
  const Trajectory traj(
      world.trajectory,
      world.realism.enabled ? rideGround(world.geometry.ground, world.realism) : world.geometry.ground,
      opt.duration_s);
  placeRealismObjects(world, traj, opt.seed, draw);
  Scene scene(world.geometry);
  scene.setMovers(draw.movers);
  stats.max_horizontal_acc_mps2 = traj.maxHorizontalAcc();
  stats.movers = draw.movers.size();
  stats.primitives = scene.primitiveCount();

  ImuSimConfig imu_cfg = world.imu;
  imu_cfg.noise = opt.noise;
  if (opt.noise) {  // initial biases drawn per seed; exact runs have none
    Rng bias_rng(opt.seed, /*stream=*/3);
    for (int i = 0; i < 3; ++i) imu_cfg.gyro_bias0[i] += world.imu_gyro_bias_sigma * bias_rng.gaussian();
    for (int i = 0; i < 3; ++i) imu_cfg.acc_bias0[i] += world.imu_acc_bias_sigma * bias_rng.gaussian();
  }
  ImuSimulator imu(imu_cfg, world.gravity_mps2, opt.seed);
  WheelSimulator wheels(world.wheel);
  LidarSimConfig lidar_cfg = world.lidar;
  if (!opt.noise) {
    lidar_cfg.range_noise_m = 0.0;
    lidar_cfg.dropout_prob = 0.0;
  }
  LidarSimulator lidar(lidar_cfg, scene, traj, opt.seed);
  velodyne::PacketEncoder encoder(lidar_cfg.model, lidar_cfg.mode);

  pcap::PcapWriter pcap;
  if (!pcap.open((opt.out_dir / "lidar_imu.pcap").string(), 1 << 20)) throw std::runtime_error(pcap.error());
  std::ofstream can_out(opt.out_dir / "wheels.log", std::ios::binary | std::ios::trunc);
  if (!can_out) throw std::runtime_error("cannot write wheels.log");
  CandumpWriter candump(can_out);
  std::ofstream gt(opt.out_dir / "ground_truth.tum", std::ios::binary | std::ios::trunc);
  if (!gt) throw std::runtime_error("cannot write ground_truth.tum");
  gt << "# t_s x y z qx qy qz qw  (liwo-sim ground truth: the vehicle frame, rear-axle centre on the ground, in "
        "the world frame, x fwd y left z up)\n";
  const Eigen::Isometry3d T_imu_vehicle = world.wheel.T_imu_wheel;  // the true mounting, not the written one

  const auto dur_ns = static_cast<int64_t>(std::llround(opt.duration_s * 1e9));
  const auto imu_period = static_cast<int64_t>(std::llround(1e9 / world.imu.rate_hz));
  const auto wheel_period = static_cast<int64_t>(std::llround(1e9 / world.wheel.rate_hz));
  const auto gt_period = static_cast<int64_t>(std::llround(1e9 / opt.gt_rate_hz));
  const auto pos_period = static_cast<int64_t>(std::llround(1e9 / opt.position_packet_rate_hz));
  const auto step_ns = static_cast<int64_t>(std::llround(kWheelStepS * 1e9));
  const int64_t lidar_latency = lidar.packetPeriodNs();  // a packet leaves after its last firing

  int64_t t_imu = 0, t_wheel = 0, t_gt = 0, t_pos = 0, t_step = 0;
  int64_t t_lidar = opt.lidar ? lidar.nextPacketTimeNs() + lidar_latency : INT64_MAX;
  uint32_t imu_seq = 0, can_count = 0;
  std::array<uint8_t, 1206> packet{};
  bool collecting = false;

  while (true) {
    const int64_t t = std::min({t_step, t_imu, t_wheel, t_gt, t_pos, t_lidar});
    if (t > dur_ns) break;
    if (t == t_step) {  // wheel rotation first, so frames at the same time see it
      wheels.advance(traj.sample(t * 1e-9));
      t_step += step_ns;
    } else if (t == t_wheel) {
      CanFrame f = dbcEmptyFrame(msg);
      f.t_ns = kSimEpochNs + t;
      dbcInsertRaw(sig_l, static_cast<int64_t>(wheels.leftTicks(tick_modulo)), f);
      dbcInsertRaw(sig_r, static_cast<int64_t>(wheels.rightTicks(tick_modulo)), f);
      if (sig_cnt) dbcInsertRaw(*sig_cnt, can_count % (uint64_t{1} << sig_cnt->bit_length), f);
      ++can_count;
      if (sig_sum && !fillLiwoSum8(*sig_sum, f)) throw std::runtime_error("checksum signal is not one byte");
      candump.write(f, "vcan0");
      ++stats.wheel_frames;
      t_wheel += wheel_period;
    } else if (t == t_imu) {
      const ImuSample m = imu.measure(traj.sample(t * 1e-9), kSimEpochNs + t);
      ImuDatagram d;
      d.seq = imu_seq++;
      d.t_ns = m.t_ns + draw.imu_clock_offset_ns;  // the IMU's own clock (hard world: a few ms off)
      for (int i = 0; i < 3; ++i) {
        d.gyro_radps[i] = static_cast<float>(m.gyro_radps[i]);
        d.acc_mps2[i] = static_cast<float>(m.acc_mps2[i]);
      }
      const auto bytes = encodeImuDatagram(d);
      pcap.write(kSimEpochNs + t, kImuSrc, {kHostIp, kImuPort}, bytes);
      ++stats.imu_datagrams;
      t_imu += imu_period;
    } else if (t == t_gt) {
      const TrajectorySample s = traj.sample(t * 1e-9);
      const Eigen::Quaterniond q = (Eigen::Quaterniond(s.R) * Eigen::Quaterniond(T_imu_vehicle.linear())).normalized();
      const Eigen::Vector3d p = s.p + s.R * T_imu_vehicle.translation();
      const int64_t abs_ns = kSimEpochNs + t;  // exact stamp: integer seconds and nanoseconds
      gt << fmt::format("{}.{:09d} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f}\n", abs_ns / 1'000'000'000,
                        abs_ns % 1'000'000'000, p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w());
      ++stats.gt_poses;
      t_gt += gt_period;
    } else if (t == t_pos) {
      const TrajectorySample s = traj.sample(t * 1e-9);
      const double course =
          std::fmod(90.0 - std::atan2(s.v.y(), s.v.x()) * 180.0 / std::numbers::pi + 360.0, 360.0);
      const int64_t abs_ns = kSimEpochNs + t;
      const auto us_past_hour = static_cast<uint32_t>((abs_ns / 1000) % 3'600'000'000LL);
      const auto pp = velodyne::encodePositionPacket(us_past_hour, rmcSentence(abs_ns, s.p, s.speed_mps, course));
      if (opt.lidar) {
        pcap.write(abs_ns, {kLidarSrc.ip, 8308}, {kHostIp, 8308}, pp);
        ++stats.position_packets;
      }
      t_pos += pos_period;
    } else {  // t == t_lidar
      const int64_t t_first = lidar.nextPacketTimeNs();
      const bool want = opt.topview_points && opt.topview_t_s >= 0 && t_first >= opt.topview_t_s * 1e9 &&
                        t_first < (opt.topview_t_s + 60.0 / world.lidar.rpm) * 1e9;
      if (want != collecting) lidar.setDebugPoints(want ? opt.topview_points : nullptr);
      collecting = want;
      const LidarPacket& lp = lidar.nextPacket();
      const int64_t abs_first = kSimEpochNs + lp.t_first_ns;
      const auto stamp = static_cast<uint32_t>((abs_first / 1000) % 3'600'000'000LL);
      for (const auto& seq : lp.sequences) {
        if (encoder.add(seq, stamp, packet)) {
          pcap.write(kSimEpochNs + t, kLidarSrc, {kHostIp, 2368}, packet);
          ++stats.lidar_packets;
        }
      }
      t_lidar = lidar.nextPacketTimeNs() + lidar_latency;
    }
  }
  if (!pcap.flush()) throw std::runtime_error(pcap.error());
  pcap.close();
  can_out.close();
  gt.close();
  if (!gt) throw std::runtime_error("write of ground_truth.tum failed");

  RecordingManifest m;
  m.generator = opt.generator;
  m.lidar.model = std::string(velodyne::modelName(world.lidar.model));
  m.lidar.model.erase(std::remove(m.lidar.model.begin(), m.lidar.model.end(), '-'), m.lidar.model.end());
  m.lidar.return_mode = world.lidar.mode == velodyne::ReturnMode::Dual   ? "dual"
                        : world.lidar.mode == velodyne::ReturnMode::Last ? "last"
                                                                         : "strongest";
  m.lidar.rpm = world.lidar.rpm;
  m.lidar.T_imu_lidar = draw.T_imu_lidar_written;  // the calibration as told (hard world: slightly wrong)
  m.imu.port = kImuPort;
  m.imu.rate_hz = world.imu.rate_hz;
  m.imu.gyro_noise_density = opt.noise ? world.imu.gyro_noise_density : 0.0;
  m.imu.acc_noise_density = opt.noise ? world.imu.acc_noise_density : 0.0;
  m.imu.gyro_bias_random_walk = opt.noise ? world.imu.gyro_bias_random_walk : 0.0;
  m.imu.acc_bias_random_walk = opt.noise ? world.imu.acc_bias_random_walk : 0.0;
  m.wheel.dbc = dbc_copy.filename().string();
  m.wheel.message = names.message;
  m.wheel.signal_left = names.left;
  m.wheel.signal_right = names.right;
  m.wheel.signal_counter = names.counter;
  m.wheel.signal_checksum = names.checksum;
  m.wheel.checksum_kind = names.checksum.empty() ? "none" : "liwo_sum8";
  m.wheel.kind = "pulse";
  m.wheel.ticks_per_rev = world.wheel.ticks_per_rev;
  m.wheel.rate_hz = world.wheel.rate_hz;
  m.wheel.diameter_left_m = m.wheel.diameter_right_m = world.wheel.diameter_m;  // nominal: errors are unknown
  m.wheel.track_width_m = draw.track_width_written_m;
  m.wheel.T_imu_wheel = draw.T_imu_wheel_written;
  m.gravity_mps2 = world.gravity_mps2;
  saveManifest(opt.out_dir / "manifest.yaml", m);
  writeSimTruth(opt.out_dir / "sim_truth.yaml", world, draw);
  stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return stats;
}

void writeTopViewPgm(const std::filesystem::path& path, const std::vector<Eigen::Vector3f>& points,
                     const Eigen::Vector2d& center, double half_extent_m, double m_per_px, const Ground* ground) {
  const int n = static_cast<int>(2.0 * half_extent_m / m_per_px);
  std::vector<uint8_t> img(static_cast<size_t>(n) * n, 0);
  for (const auto& p : points) {
    const int c = static_cast<int>((p.x() - center.x() + half_extent_m) / m_per_px);
    const int r = static_cast<int>((half_extent_m - (p.y() - center.y())) / m_per_px);  // north up
    if (c < 0 || r < 0 || c >= n || r >= n) continue;
    // Ground returns dim, everything above the ground bright by height (up to 10 m).
    const double h = p.z() - (ground ? ground->height(p.x(), p.y()) : 0.0);
    const auto v = static_cast<uint8_t>(h < 0.3 ? 70.0 : 150.0 + 105.0 * std::min(1.0, h / 10.0));
    uint8_t& px = img[static_cast<size_t>(r) * n + c];
    px = std::max(px, v);
  }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << "P5\n" << n << " " << n << "\n255\n";
  f.write(reinterpret_cast<const char*>(img.data()), static_cast<std::streamsize>(img.size()));
  if (!f) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace liwo::sim
