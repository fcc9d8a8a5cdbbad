#pragma once
// `liwo-replay --print-config`: the liwod YAML (docs/daemon.md, session-2 schema) that receives this recording
// as liwo-replay sends it: ports, addresses, CAN interface, DBC and wheel signals, extrinsics, noise, mode.
#include <filesystem>
#include <string>

#include "liwo/tools/recording.hpp"

namespace liwo::replay {

struct PrintConfigOptions {
  std::string dest = "127.0.0.1";  // where liwo-replay sends: liwod binds there
  std::string can_iface = "vcan0";
  int port_offset = 0;                          // liwo-replay --port-offset
  bool lidar = true, imu = true, wheel = true;  // --only
  bool has_wheel_frames = true;                 // the recording's wheels.log holds frames
};

// The source address this host uses to reach dest (what liwod sees as the sender), e.g. 127.0.0.1 for
// loopback; empty if it cannot be determined (then no allowed_source is written).
std::string sourceAddressFor(const std::string& dest);

// Throws std::runtime_error when the recording cannot be described (a LiDAR model liwod does not know).
std::string liwodConfigYaml(const RecordingManifest& m, const std::filesystem::path& manifest_path,
                            const PrintConfigOptions& opt);

}  // namespace liwo::replay
