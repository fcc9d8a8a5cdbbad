#include "liwo/tools/sim_lidar.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "liwo/core/so3.hpp"

namespace liwo::sim {
namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
}

LidarSimulator::LidarSimulator(const LidarSimConfig& cfg, Scene& scene, const Trajectory& traj, uint64_t seed)
    : cfg_(cfg),
      scene_(scene),
      traj_(traj),
      rng_(seed, /*stream=*/2),
      rng_hard_(seed, /*stream=*/5),
      lasers_(velodyne::lasersPerSequence(cfg.model)),
      firings_per_packet_(velodyne::firingsPerPacket(cfg.model, cfg.mode)),
      packet_ns_(velodyne::packetDurationNs(cfg.model, cfg.mode)),
      deg_per_ns_(360.0 * cfg.rpm / 60.0 * 1e-9) {
  for (int l = 0; l < lasers_; ++l) {
    cos_el_[l] = std::cos(velodyne::laserElevationDeg(cfg.model, l) * kDeg);
    sin_el_[l] = std::sin(velodyne::laserElevationDeg(cfg.model, l) * kDeg);
    az_off_[l] = velodyne::laserAzimuthOffsetDeg(cfg.model, l);
  }
}

Eigen::Vector3d LidarSimulator::laserDirection(int laser, double azimuth_deg) const {
  const double a = (azimuth_deg + az_off_[laser]) * kDeg;
  return {cos_el_[laser] * std::cos(a), -cos_el_[laser] * std::sin(a), sin_el_[laser]};
}

LidarSimulator::Return LidarSimulator::toReturn(const Hit& h, const Eigen::Vector3d& d, bool noisy) {
  Return r;
  if (h.range_m > cfg_.max_range_m || h.range_m < cfg_.min_range_m) return r;
  if (noisy && rng_.uniform() < cfg_.dropout_prob) return r;
  const double cos_inc = std::abs(h.normal.dot(d));
  // Intensity: reflectivity x incidence, weaker with range; the sensor's 8-bit calibrated scale.
  const double inten = 255.0 * h.reflectivity * (0.3 + 0.7 * cos_inc) / (1.0 + h.range_m / 150.0);
  r.intensity = static_cast<uint8_t>(std::clamp(inten, 1.0, 255.0));
  const double range = h.range_m + (noisy ? cfg_.range_noise_m * rng_.gaussian() : 0.0);
  r.range_m = static_cast<float>(std::max(range, cfg_.min_range_m));
  return r;
}

std::optional<Hit> LidarSimulator::castScattering(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                                  double t_max) {
  // A crown is a cloud of leaves: the beam stops at an exponential depth inside it, or passes through.
  double t0 = 0.0;
  for (int k = 0; k < 8; ++k) {
    auto h = scene_.cast(o + t0 * d, d, 0.0, t_max - t0);
    if (!h) return std::nullopt;
    h->range_m += t0;
    if (!h->foliage) return h;
    const double depth = -cfg_.foliage_free_path_m * std::log(1.0 - rng_hard_.uniform());
    if (depth < h->chord_m) {
      // Stopped inside unless something solid (a trunk) comes first.
      const auto inner = scene_.cast(o + (h->range_m + 1e-3) * d, d, 0.0, depth);
      if (inner && !inner->foliage) {
        Hit s = *inner;
        s.range_m += h->range_m + 1e-3;
        return s;
      }
      h->range_m += depth;
      h->foliage = false;  // no second pass for the stopped part
      return h;
    }
    t0 = h->range_m + h->chord_m + 1e-3;  // through the crown
  }
  return std::nullopt;
}

void LidarSimulator::fire(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Return& strongest, Return& last) {
  strongest = last = Return{};
  const double t_max = cfg_.max_range_m + 1.0;
  const auto h = cfg_.foliage_free_path_m > 0.0 ? castScattering(o, d, t_max) : scene_.cast(o, d, 0.0, t_max);
  if (cfg_.outlier_prob > 0.0 && rng_hard_.uniform() < cfg_.outlier_prob) {
    // A spurious return (dust, rain, multipath) anywhere in front of the surface.
    const double far = std::min(h ? h->range_m : cfg_.max_range_m, 40.0);
    const double r = cfg_.min_range_m + (far - cfg_.min_range_m) * rng_hard_.uniform();
    if (r > cfg_.min_range_m) {
      strongest.range_m = last.range_m = static_cast<float>(r);
      strongest.intensity = last.intensity = static_cast<uint8_t>(1 + rng_hard_.next() % 30);
      return;
    }
  }
  if (!h) return;
  strongest = last = toReturn(*h, d, true);
  if (!h->foliage || cfg_.mode == velodyne::ReturnMode::Strongest || strongest.range_m <= 0.f) return;
  // A tree crown: part of the beam goes through and the last return comes from what lies behind.
  if (rng_.uniform() >= cfg_.foliage_pass_prob) return;
  const auto behind = scene_.cast(o + (h->range_m + 0.3) * d, d, 0.0, cfg_.max_range_m - h->range_m);
  if (!behind) return;
  Hit far = *behind;
  far.range_m += h->range_m + 0.3;
  const Return second = toReturn(far, d, true);
  if (second.range_m <= 0.f) return;
  last = second;
  if (second.intensity > strongest.intensity) strongest = second;
}

const LidarPacket& LidarSimulator::nextPacket() {
  const int64_t t_packet = next_packet_++ * packet_ns_;
  packet_.t_first_ns = t_packet;
  packet_.sequences.clear();
  const bool dual = cfg_.mode == velodyne::ReturnMode::Dual;
  const int64_t period = velodyne::sequencePeriodNs(cfg_.model);
  Eigen::Vector3d p0, p1;
  Eigen::Matrix3d R0, R1;
  for (int j = 0; j < firings_per_packet_; ++j) {
    const int64_t t_seq = t_packet + velodyne::firingOffsetNs(cfg_.model, j, 0);
    // Sensor pose at the sequence start and one period later; lasers in between are interpolated.
    traj_.pose(t_seq * 1e-9, p0, R0);
    traj_.pose((t_seq + period) * 1e-9, p1, R1);
    const Eigen::Vector3d dtheta = so3::log(R0.transpose() * R1);
    const double az_seq = std::fmod(deg_per_ns_ * static_cast<double>(t_seq), 360.0);
    velodyne::FiringSequence strongest_seq, last_seq;
    strongest_seq.azimuth_deg = last_seq.azimuth_deg = az_seq;
    for (int l = 0; l < lasers_; ++l) {
      const int64_t dt = velodyne::firingOffsetNs(cfg_.model, j, l) - (t_seq - t_packet);
      const double alpha = static_cast<double>(dt) / static_cast<double>(period);
      const Eigen::Matrix3d R_imu = R0 * so3::exp(alpha * dtheta);
      const Eigen::Vector3d p_imu = p0 + alpha * (p1 - p0);
      const Eigen::Vector3d o = p_imu + R_imu * cfg_.T_imu_lidar.translation();
      const Eigen::Vector3d d = R_imu * (cfg_.T_imu_lidar.rotation() *
                                         laserDirection(l, az_seq + deg_per_ns_ * static_cast<double>(dt)));
      Return s, la;
      scene_.setTime(static_cast<double>(t_packet + velodyne::firingOffsetNs(cfg_.model, j, l)) * 1e-9);
      fire(o, d, s, la);
      if (debug_points_ && s.range_m > 0.f) debug_points_->push_back((o + s.range_m * d).cast<float>());
      const Return& single = cfg_.mode == velodyne::ReturnMode::Last ? la : s;
      strongest_seq.range_m[l] = single.range_m;
      strongest_seq.intensity[l] = single.intensity;
      last_seq.range_m[l] = la.range_m;
      last_seq.intensity[l] = la.intensity;
    }
    if (dual) packet_.sequences.push_back(last_seq);  // encoder order: last, then strongest
    packet_.sequences.push_back(strongest_seq);
  }
  return packet_;
}

}  // namespace liwo::sim
