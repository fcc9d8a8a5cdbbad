// The liwod config that matches a recording replayed by liwo-replay.
#include "liwo/tools/replay_config.hpp"

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "liwo/core/noise.hpp"
#include "liwo/drivers/udp_receiver.hpp"

namespace liwo::replay {
namespace {

std::string liwodModel(const std::string& manifest_model) {
  if (manifest_model == "VLP16") return "VLP-16";
  if (manifest_model == "VLP32C") return "VLP-32C";
  if (manifest_model == "HDL32E") return "HDL-32E";
  throw std::runtime_error("--print-config: LiDAR model '" + manifest_model + "' has no liwod name");
}

std::string num(double v) {
  return fmt::format("{}", v);
}  // shortest round-trip form

std::string transform(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d t = T.translation();
  const Eigen::Quaterniond q(T.rotation());
  return fmt::format("{{xyz: [{}, {}, {}], quat_xyzw: [{}, {}, {}, {}]}}", num(t.x()), num(t.y()), num(t.z()),
                     num(q.x()), num(q.y()), num(q.z()), num(q.w()));
}

}  // namespace

std::string sourceAddressFor(const std::string& dest) {
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(9);
  if (inet_pton(AF_INET, dest.c_str(), &to.sin_addr) != 1) return "";
  UniqueFd fd(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
  if (fd.get() < 0) return "";
  // connect() on UDP sends nothing: it only picks the route and thus the local address.
  if (::connect(fd.get(), reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0) return "";
  sockaddr_in local{};
  socklen_t len = sizeof local;
  if (::getsockname(fd.get(), reinterpret_cast<sockaddr*>(&local), &len) != 0) return "";
  char text[INET_ADDRSTRLEN] = {};
  if (inet_ntop(AF_INET, &local.sin_addr, text, sizeof text) == nullptr) return "";
  return text;
}

std::string liwodConfigYaml(const RecordingManifest& m, const std::filesystem::path& manifest_path,
                            const PrintConfigOptions& opt) {
  const bool imu = opt.imu;
  const bool wheel = opt.wheel && opt.has_wheel_frames && imu;
  const char* mode = wheel ? "liwo" : (imu ? "lio" : "lidar");
  const std::string source = sourceAddressFor(opt.dest);
  const std::string allowed = source.empty() ? "" : "    allowed_source: " + source + "\n";
  std::string y;
  y += fmt::format("# liwod config for the recording {} as liwo-replay sends it\n",
                   std::filesystem::absolute(manifest_path.parent_path()).lexically_normal().string());
  y += fmt::format("# (liwo-replay --recording ... --dest {} --can-iface {}). Generated; see docs/replay.md.\n",
                   opt.dest, opt.can_iface);
  y += fmt::format("mode: {}\n", mode);
  y += "deadline_ms: 100\n";
  y += "sensors:\n";
  y += "  lidar:\n";
  y += fmt::format("    model: {}\n", liwodModel(m.lidar.model));
  y += fmt::format("    bind_address: {}\n", opt.dest);
  y += fmt::format("    port: {}\n", m.lidar.port + opt.port_offset);
  y += allowed;
  y += fmt::format("    return_mode: {}\n", m.lidar.return_mode);
  y += fmt::format("    time_offset_ns: {}\n", m.lidar.time_offset_ns);
  if (imu) {
    y += "  imu:\n";
    y += fmt::format("    port: {}\n", m.imu.port + opt.port_offset);
    y += fmt::format("    bind_address: {}\n", opt.dest);
    y += allowed;
    y += fmt::format("    time_offset_ns: {}\n", m.imu.time_offset_ns);
  }
  if (wheel) {
    const WheelManifest& w = m.wheel;
    const auto dbc = std::filesystem::absolute(resolveInRecording(manifest_path, w.dbc)).lexically_normal();
    y += "  can:\n";
    y += fmt::format("    iface: {}\n", opt.can_iface);
    y += fmt::format("    dbc: {}\n", dbc.string());
    y += fmt::format("    time_offset_ns: {}\n", w.time_offset_ns);
    y += "    wheel:\n";
    y += fmt::format("      kind: {}\n", w.kind);
    y += fmt::format("      left: {{message: {}, signal: {}}}\n", w.message, w.signal_left);
    y += fmt::format("      right: {{message: {}, signal: {}}}\n", w.message, w.signal_right);
    if (!w.signal_counter.empty()) y += fmt::format("      counter: {}\n", w.signal_counter);
    if (!w.signal_checksum.empty()) y += fmt::format("      checksum: {}\n", w.signal_checksum);
    y += fmt::format("      checksum_kind: {}\n", w.checksum_kind);
    if (w.kind == "pulse") y += fmt::format("      ticks_per_rev: {}\n", w.ticks_per_rev);
    y += fmt::format("      diameter_left_m: {}\n", num(w.diameter_left_m));
    y += fmt::format("      diameter_right_m: {}\n", num(w.diameter_right_m));
    y += fmt::format("      track_width_m: {}\n", num(w.track_width_m));
  }
  y += "sync:\n";
  y += "  max_wait_ms: 30\n";
  y += "extrinsics:\n";
  y += fmt::format("  T_imu_lidar: {}\n", transform(m.lidar.T_imu_lidar));
  if (wheel) y += fmt::format("  T_imu_wheel: {}\n", transform(m.wheel.T_imu_wheel));
  // Odometry is of the vehicle frame, the recording's ground truth's, in every mode (also without wheels).
  y += fmt::format("  T_imu_vehicle: {}\n", transform(m.T_imu_vehicle.value_or(m.wheel.T_imu_wheel)));
  if (imu) {
    // The estimator's tuned noise, as liwo-run uses on the same recording: one recording, one answer. The
    // recording's densities (the sensor's own white noise) are too stiff for it: unmodelled vibration and
    // discretisation cost solver iterations without gaining accuracy (docs/measurements.md "Latency").
    const ImuWheelNoise tuned;
    y += fmt::format("# the recording's IMU densities: acc {}, gyro {}, acc bias walk {}, gyro bias walk {}\n",
                     num(m.imu.acc_noise_density), num(m.imu.gyro_noise_density), num(m.imu.acc_bias_random_walk),
                     num(m.imu.gyro_bias_random_walk));
    y += "noise:\n";
    y += fmt::format("  acc_noise_density: {}\n", num(tuned.acc_noise_density));
    y += fmt::format("  gyro_noise_density: {}\n", num(tuned.gyro_noise_density));
    y += fmt::format("  acc_bias_random_walk: {}\n", num(tuned.acc_bias_rw));
    y += fmt::format("  gyro_bias_random_walk: {}\n", num(tuned.gyro_bias_rw));
  }
  return y;
}

}  // namespace liwo::replay
