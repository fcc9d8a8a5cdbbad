#pragma once
// The simulated vehicle's motion: a planar path (straights and turns whose curvature ramps smoothly in and out)
// driven with a time speed profile (smooth ramps, holds and stops), draped on the ground height field.
// Position, velocity and acceleration are analytic, so the simulated IMU is consistent with the ground truth.
// Ground-truth frame = IMU/body frame: x forward, y left, z up, at imu_height_m above the rear-axle ground point.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "liwo/tools/sim_scene.hpp"

namespace liwo::sim {

struct PathSegment {
  double length_m = 10.0;
  double turn_rad = 0.0;  // 0 = straight; positive = left
};

// Ramp from the previous speed to speed_mps (C2 quintic smoothstep, peak |acc| = max_acc), then hold for hold_s.
struct SpeedPhase {
  double speed_mps = 0.0;
  double hold_s = 0.0;
};

struct TrajectorySpec {
  Eigen::Vector2d start_xy = Eigen::Vector2d::Zero();
  double start_yaw_rad = 0.0;
  double imu_height_m = 0.5;
  std::vector<PathSegment> path;
  bool loop = false;  // repeat the path (a closed path comes back to its start); else go straight after it
  std::vector<SpeedPhase> phases;
  int repeat_from = -1;  // after the last phase, continue with phase repeat_from..end cyclically; -1: hold
  double max_acc_mps2 = 1.0;
  double turn_ramp_fraction = 0.25;  // part of a turn's length at each end where the curvature ramps
};

struct TrajectorySample {
  double t_s = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();           // IMU position in world
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();       // IMU -> world
  Eigen::Vector3d v = Eigen::Vector3d::Zero();           // world velocity
  Eigen::Vector3d a = Eigen::Vector3d::Zero();           // world acceleration
  Eigen::Vector3d omega_body = Eigen::Vector3d::Zero();  // angular velocity in the IMU frame
  double path_s_m = 0.0;
  double speed_mps = 0.0;  // horizontal speed along the path
};

class Trajectory {
 public:
  // Precomputes the speed phases up to duration_s (evaluation beyond holds the last state's speed).
  Trajectory(const TrajectorySpec& spec, const Ground& ground, double duration_s);

  TrajectorySample sample(double t_s) const;
  // Position and rotation only (cheaper; used per LiDAR firing sequence).
  void pose(double t_s, Eigen::Vector3d& p, Eigen::Matrix3d& R) const;

  // Planar pose (x, y, heading) of the path at arc length s (laps and the straight extension included).
  void pathPose(double s_m, double& x, double& y, double& psi) const {
    double kappa = 0.0;
    pathAt(s_m, x, y, psi, kappa);
  }
  // Length of one lap of the path (0: no path, straight ahead).
  double pathLength() const { return path_length_; }
  bool loops() const { return spec_.loop; }

  double duration() const { return duration_s_; }
  // Largest horizontal (lateral + longitudinal) acceleration over the run, sampled at 20 Hz (a sanity figure).
  double maxHorizontalAcc() const;

 private:
  struct Phase {
    double t0, ramp_s, v0, v1, s0, t_end;
  };
  struct Seg {
    double s0, length, turn, psi0, kappa_max;
  };
  struct Knot {
    double s, x, y;
    int seg;
  };

  void speedAt(double t, double& s, double& v, double& a) const;
  double headingAt(int seg, double s_local, double& kappa) const;
  // Planar pose on the path at arc length s (with loop / straight extension).
  void pathAt(double s, double& x, double& y, double& psi, double& kappa) const;
  void pathLocal(double s, double& x, double& y, double& psi, double& kappa) const;  // s in [0, length]
  Eigen::Matrix3d orientation(double x, double y, double psi) const;

  TrajectorySpec spec_;
  Ground ground_;
  double duration_s_;
  std::vector<Phase> phases_;
  std::vector<Seg> segs_;
  std::vector<Knot> knots_;
  double path_length_ = 0.0;
  double end_x_ = 0.0, end_y_ = 0.0, end_psi_ = 0.0;  // local pose at the path's end
};

}  // namespace liwo::sim
