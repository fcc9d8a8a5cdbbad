#pragma once
// Reads a recording v1 folder (docs/recording.md) back into the estimator's types with the same decoders liwod
// uses: IMU datagrams and Velodyne packets from the pcap, wheel frames from the candump log through the DBC.
// IMU and wheel samples are small and loaded at open; sweeps are streamed so long recordings fit in memory.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "liwo/core/output_frame.hpp"
#include "liwo/core/types.hpp"
#include "liwo/drivers/imu_datagram.hpp"
#include "liwo/drivers/pcap_file.hpp"
#include "liwo/drivers/sweep_assembler.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/drivers/wheel_decoder.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo {

// The decoder settings a manifest implies (also what liwod's config for this recording must say).
velodyne::DecoderConfig lidarDecoderConfig(const LidarManifest& m);
WheelDecoderConfig wheelDecoderConfig(const WheelManifest& m);
Extrinsics recordingExtrinsics(const RecordingManifest& m);
// The recording's ground truth as poses of `frame`, moved with the manifest's extrinsics when the file holds
// another frame (docs/recording.md); empty when the recording has none.
eval::Trajectory recordingGroundTruth(const std::filesystem::path& dir_or_manifest, OutputFrame frame);

struct RecordingReadStats {
  ImuStreamStats imu;
  WheelDecoderStats wheel;
  int64_t wheel_bad_lines = 0;
  velodyne::DecoderStats lidar;
  velodyne::SweepStats sweeps;
  uint64_t other_datagrams = 0;  // datagrams to ports the manifest does not name
};

class RecordingReader {
 public:
  // Throws std::runtime_error (ManifestError for the manifest) naming the file and the problem.
  // Rotations are cut where the clockwise azimuth crosses cut_azimuth_deg (default 0: the LiDAR's +x), as liwod's
  // sensors.lidar.cut_azimuth_deg.
  explicit RecordingReader(const std::filesystem::path& dir_or_manifest, int slices_per_rotation = 1,
                           std::optional<double> cut_azimuth_deg = std::nullopt);
  ~RecordingReader();
  RecordingReader(const RecordingReader&) = delete;
  RecordingReader& operator=(const RecordingReader&) = delete;

  const RecordingManifest& manifest() const { return manifest_; }
  const std::filesystem::path& manifestPath() const { return manifest_path_; }
  const std::vector<ImuSample>& imu() const { return imu_; }
  const std::vector<WheelSample>& wheel() const { return wheel_; }

  // The next sweep in time order (times already on the IMU clock); false at the end of the capture.
  // Throws std::runtime_error when the pcap is corrupt (the sweeps before it were delivered).
  bool nextSweep(Sweep& out);
  const RecordingReadStats& stats() const { return stats_; }
  double cutAzimuthDeg() const { return cut_azimuth_deg_; }

 private:
  void loadImuAndWheel();
  bool popReady(Sweep& out);

  std::filesystem::path manifest_path_;
  RecordingManifest manifest_;
  std::vector<ImuSample> imu_;
  std::vector<WheelSample> wheel_;
  pcap::PcapReader pcap_;
  std::unique_ptr<velodyne::PacketDecoder> decoder_;
  std::unique_ptr<velodyne::SweepAssembler> assembler_;
  bool flushed_ = false;
  RecordingReadStats stats_;
  double cut_azimuth_deg_ = 0.0;
};

}  // namespace liwo
