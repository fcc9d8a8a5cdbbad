#pragma once
// Simulated spinning LiDAR, modelled per firing: every laser of every firing sequence is cast at its own time
// (Velodyne timing tables) from the sensor pose at that time, so motion distortion is as on the real sensor.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <vector>

#include "liwo/drivers/velodyne_calibration.hpp"
#include "liwo/drivers/velodyne_encoder.hpp"
#include "liwo/tools/sim_random.hpp"
#include "liwo/tools/sim_scene.hpp"
#include "liwo/tools/sim_trajectory.hpp"

namespace liwo::sim {

struct LidarSimConfig {
  velodyne::Model model = velodyne::Model::VLP16;
  velodyne::ReturnMode mode = velodyne::ReturnMode::Strongest;
  double rpm = 600.0;
  double max_range_m = 100.0;
  double min_range_m = 0.8;
  double range_noise_m = 0.02;       // 1-sigma
  double dropout_prob = 0.01;        // a return lost at random
  double foliage_pass_prob = 0.4;    // a tree crown lets the beam through to a second surface
  double foliage_free_path_m = 0.0;  // > 0: a crown returns from an exponential depth inside it (hard world)
  double outlier_prob = 0.0;         // a return replaced by a random range in front of the hit (dust, rain)
  Eigen::Isometry3d T_imu_lidar = Eigen::Isometry3d::Identity();
};

// One simulated data packet: its firings (one or two per firing in dual mode, in encoder order) and the time of
// its first firing in simulation time (ns from the start).
struct LidarPacket {
  int64_t t_first_ns = 0;
  std::vector<velodyne::FiringSequence> sequences;
};

class LidarSimulator {
 public:
  LidarSimulator(const LidarSimConfig& cfg, Scene& scene, const Trajectory& traj, uint64_t seed);

  // Firings of the next packet (packets follow back to back at the sensor's packet period).
  const LidarPacket& nextPacket();
  int64_t packetPeriodNs() const { return packet_ns_; }
  int64_t nextPacketTimeNs() const { return next_packet_ * packet_ns_; }

  // Unit direction of a laser in the sensor frame at a given firing azimuth (REP-103, clockwise azimuth).
  Eigen::Vector3d laserDirection(int laser, double azimuth_deg) const;

  // Debug: when set, the world position of every (strongest) return is appended here.
  void setDebugPoints(std::vector<Eigen::Vector3f>* points) { debug_points_ = points; }

 private:
  struct Return {
    float range_m = 0.f;
    uint8_t intensity = 0;
  };
  void fire(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Return& strongest, Return& last);
  std::optional<Hit> castScattering(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max);
  Return toReturn(const Hit& h, const Eigen::Vector3d& d, bool noisy);

  LidarSimConfig cfg_;
  Scene& scene_;
  const Trajectory& traj_;
  Rng rng_;
  Rng rng_hard_;  // the hard world's draws, apart so that today's scenes keep their bytes
  int lasers_;
  int firings_per_packet_;
  int64_t packet_ns_;
  int64_t next_packet_ = 0;
  double deg_per_ns_;
  std::array<double, 32> cos_el_{}, sin_el_{}, az_off_{};
  LidarPacket packet_;
  std::vector<Eigen::Vector3f>* debug_points_ = nullptr;
};

}  // namespace liwo::sim
