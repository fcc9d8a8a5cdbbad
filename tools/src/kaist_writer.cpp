// Recording -> KAIST Complex Urban layout (see kaist_writer.hpp).
#include "liwo/tools/kaist_writer.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "liwo/drivers/pcap_file.hpp"
#include "liwo/tools/output_file.hpp"
#include "liwo/drivers/velodyne_decoder.hpp"
#include "liwo/tools/recording.hpp"
#include "liwo/tools/recording_reader.hpp"
#include "liwo/tools/trajectory.hpp"

namespace liwo::kaist {
namespace fs = std::filesystem;

namespace {

using tools::closeOutputFile;
using tools::openOutputFile;

void writeExtrinsic(const fs::path& p, const Eigen::Isometry3d& T, const char* what) {
  std::ofstream f = openOutputFile(p);
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d ypr = R.eulerAngles(2, 1, 0);
  f << "# " << what << " extrinsic calibration parameter (written by liwo from a recording)\n";
  f << fmt::format("RPY: {:.9f} {:.9f} {:.9f}\n", ypr.z(), ypr.y(), ypr.x());
  f << fmt::format("R: {:.12f} {:.12f} {:.12f} {:.12f} {:.12f} {:.12f} {:.12f} {:.12f} {:.12f}\n", R(0, 0), R(0, 1),
                   R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2));
  f << fmt::format("T: {:.9f} {:.9f} {:.9f}\n", T.translation().x(), T.translation().y(), T.translation().z());
  closeOutputFile(f, p);
}

double wrap360(double deg) {
  deg = std::fmod(deg, 360.0);
  return deg < 0.0 ? deg + 360.0 : deg;
}

}  // namespace

LayoutWriterStats writeKaistLayout(const fs::path& recording_dir, const fs::path& out_dir,
                                   const LayoutWriterOptions& opt) {
  if (opt.scan_period_ns <= 0) throw std::runtime_error("KAIST layout: scan period must be positive");
  const RecordingReader rec(recording_dir);
  const RecordingManifest& m = rec.manifest();
  if (m.wheel.diameter_left_m <= 0.0 || m.wheel.diameter_right_m <= 0.0 || m.wheel.track_width_m <= 0.0)
    throw std::runtime_error(recording_dir.string() + ": the KAIST layout needs wheel diameters and the track");
  const fs::path cal = out_dir / "calibration", sd = out_dir / "sensor_data", vlp = sd / "VLP_left";
  fs::create_directories(cal);
  fs::create_directories(vlp);
  LayoutWriterStats st;

  // Calibration: the dataset's vehicle frame is the recording's (by default the rear-axle centre).
  const Eigen::Isometry3d T_vehicle_imu = recordingExtrinsics(m).T_imu_vehicle.value_or(m.wheel.T_imu_wheel).inverse();
  writeExtrinsic(cal / "Vehicle2IMU.txt", T_vehicle_imu, "Vehicle to IMU");
  writeExtrinsic(cal / "Vehicle2LeftVLP.txt", T_vehicle_imu * m.lidar.T_imu_lidar, "Vehicle to left Velodyne");
  {
    std::ofstream f = openOutputFile(cal / "EncoderParameter.txt");
    f << "# Encoder calibrated parameter (written by liwo from a recording)\n";
    f << fmt::format("Encoder resolution: {}\nEncoder left wheel diameter: {:.9f}\n", opt.encoder_resolution,
                     m.wheel.diameter_left_m);
    f << fmt::format("Encoder right wheel diameter: {:.9f}\nEncoder wheel base: {:.9f}\n", m.wheel.diameter_right_m,
                     m.wheel.track_width_m);
    closeOutputFile(f, cal / "EncoderParameter.txt");
  }

  std::vector<std::pair<int64_t, const char*>> stamps;  // data_stamp.csv
  {
    const fs::path p = sd / "xsens_imu.csv";
    std::ofstream f = openOutputFile(p);
    for (const ImuSample& s : rec.imu()) {
      // Orientation columns are the Xsens filter's output, which liwo does not read: identity.
      f << fmt::format("{},0,0,0,1,0,0,0,{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},0,0,0\n", s.t_ns,
                       s.gyro_radps.x(), s.gyro_radps.y(), s.gyro_radps.z(), s.acc_mps2.x(), s.acc_mps2.y(),
                       s.acc_mps2.z());
      stamps.emplace_back(s.t_ns, "imu");
      ++st.imu_samples;
    }
    closeOutputFile(f, p);
  }
  {
    // Cumulative counts from the decoded speeds, with the fractional count carried so that nothing is lost.
    const fs::path p = sd / "encoder.csv";
    std::ofstream f = openOutputFile(p);
    const double left_m = M_PI * m.wheel.diameter_left_m / opt.encoder_resolution;
    const double right_m = M_PI * m.wheel.diameter_right_m / opt.encoder_resolution;
    double left = 0.0, right = 0.0;
    const auto& w = rec.wheel();
    for (std::size_t i = 0; i < w.size(); ++i) {
      if (i > 0) {
        const double dt_s = 1e-9 * static_cast<double>(w[i].t_ns - w[i - 1].t_ns);
        left += 0.5 * (w[i].left_mps + w[i - 1].left_mps) * dt_s / left_m;
        right += 0.5 * (w[i].right_mps + w[i - 1].right_mps) * dt_s / right_m;
      }
      f << fmt::format("{},{},{}\n", w[i].t_ns, static_cast<int64_t>(std::floor(left)),
                       static_cast<int64_t>(std::floor(right)));
      stamps.emplace_back(w[i].t_ns, "encoder");
      ++st.encoder_samples;
    }
    closeOutputFile(f, p);
  }

  // LiDAR: decoded points in firing order, cut into scans by time.
  pcap::PcapReader pcap;
  const fs::path pcap_path = resolveInRecording(recording_dir / "manifest.yaml", m.lidar_imu_pcap);
  if (!pcap.open(pcap_path.string())) throw std::runtime_error(pcap.error());
  velodyne::PacketDecoder decoder(lidarDecoderConfig(m.lidar));
  std::vector<Point> pts, scan;
  std::vector<velodyne::PointInfo> infos;
  int64_t scan_end_ns = 0;
  bool started = false;
  double start_az = 0.0, prev_az = -1.0, rotation = 0.0;
  auto writeScan = [&]() {
    if (scan.empty()) return;
    const int64_t stamp = scan.back().t_ns;
    const fs::path p = vlp / fmt::format("{}.bin", stamp);
    std::ofstream f = openOutputFile(p);
    for (const Point& q : scan) {
      const float v[4] = {q.x, q.y, q.z, q.intensity};
      f.write(reinterpret_cast<const char*>(v), sizeof v);
    }
    closeOutputFile(f, p);
    stamps.emplace_back(stamp, "VLP_left");
    if (st.scans == 0) {
      st.min_scan_rotation_deg = st.max_scan_rotation_deg = rotation;
      st.first_scan_start_deg = start_az;
    }
    st.min_scan_rotation_deg = std::min(st.min_scan_rotation_deg, rotation);
    st.max_scan_rotation_deg = std::max(st.max_scan_rotation_deg, rotation);
    st.last_scan_start_deg = start_az;
    ++st.scans;
    st.points += scan.size();
    scan.clear();
  };
  pcap::UdpDatagram d;
  for (;;) {
    const pcap::ReadStatus rs = pcap.next(d);
    if (rs == pcap::ReadStatus::End) break;
    if (rs == pcap::ReadStatus::Error) throw std::runtime_error(pcap.error());
    if (d.dst_port != m.lidar.port) continue;
    pts.clear();
    infos.clear();
    if (!decoder.decode(d.payload, d.t_ns, pts, &infos)) continue;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      Point q = pts[i];
      q.t_ns += m.lidar.time_offset_ns;
      const double az = infos[i].sequence_azimuth_deg;
      if (!started) {  // the first scan starts at the first firing at or past first_azimuth_deg
        if (prev_az >= 0.0 && wrap360(az - opt.first_azimuth_deg) < wrap360(prev_az - opt.first_azimuth_deg)) {
          started = true;
          start_az = az;
          rotation = 0.0;
          scan_end_ns = q.t_ns + opt.scan_period_ns;
        }
        prev_az = az;
        if (!started) continue;
      }
      if (q.t_ns >= scan_end_ns) {
        writeScan();
        start_az = az;
        rotation = 0.0;
        scan_end_ns += opt.scan_period_ns;
        while (q.t_ns >= scan_end_ns) scan_end_ns += opt.scan_period_ns;  // a gap in the capture
      }
      if (az != prev_az) {
        const double step = wrap360(az - prev_az);
        if (step < 180.0) rotation += step;
        prev_az = az;
      }
      scan.push_back(q);
    }
  }
  // The scan being filled when the capture ends is not whole: it is left out.

  // Ground truth: the recording's vehicle poses, offset to UTM-like coordinates.
  const eval::Trajectory gt = recordingGroundTruth(recording_dir, OutputFrame::kVehicle);
  if (!gt.empty()) {
    const fs::path p = out_dir / "global_pose.csv";
    std::ofstream f = openOutputFile(p);
    const Eigen::Vector3d utm(opt.utm_east_m, opt.utm_north_m, opt.utm_up_m);
    for (const eval::StampedPose& s : gt) {
      const Eigen::Matrix3d R = s.q.normalized().toRotationMatrix();
      const Eigen::Vector3d t = s.p + utm;
      f << fmt::format("{},{:.12f},{:.12f},{:.12f},{:.6f},{:.12f},{:.12f},{:.12f},{:.6f},{:.12f},{:.12f},{:.12f},{:.6f}\n",
                       static_cast<int64_t>(std::llround(s.t_s * 1e9)), R(0, 0), R(0, 1), R(0, 2), t.x(), R(1, 0),
                       R(1, 1), R(1, 2), t.y(), R(2, 0), R(2, 1), R(2, 2), t.z());
      ++st.poses;
    }
    closeOutputFile(f, p);
  }

  std::stable_sort(stamps.begin(), stamps.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  const fs::path p = sd / "data_stamp.csv";
  std::ofstream f = openOutputFile(p);
  for (const auto& [t, name] : stamps) f << t << ',' << name << '\n';
  closeOutputFile(f, p);
  return st;
}

}  // namespace liwo::kaist
