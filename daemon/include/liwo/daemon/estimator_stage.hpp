#pragma once
// The pipeline's estimator slot: owns the core Estimator (CLOCK_MONOTONIC for its time budget and stage
// timings), feeds it every IMU/wheel sample, runs it on each sweep, and turns its results into what liwod
// publishes: sweep odometry with covariances, the estimator state, and a high-rate pose propagated with each IMU
// sample from the last sweep's end state (bias-corrected, with the estimator's gravity).
#include <cstdint>
#include <liwo/core/estimator.hpp>
#include <liwo/daemon/config.hpp>
#include <liwo/daemon/pipeline.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace liwo::daemon {

class EstimatorStage {
 public:
  // After this many consecutive refused sweeps (solver failures, bad input) while tracking the state is "lost".
  static constexpr int kLostAfterRejections = 5;
  // A step of the estimator clock that the host's monotonic clock does not explain is a clock jump, not a pause:
  // IMU samples backwards by more than this, or ahead by more than this plus twice the host's elapsed time
  // (integrating across would give a wild pose); sweep ends backwards by more than this. The receivers absorb
  // jumps of the IMU's clock (SensorClock); this catches what gets past them (e.g. a host clock step in lidar
  // mode): the estimator restarts on the new time base.
  static constexpr int64_t kClockJumpNs = 1'000'000'000;
  // liwo mode: the IMU-rate pose moves with the wheel speed once the last sweep end is this old (a LiDAR gap),
  // using the newest wheel sample if it is at most kWheelMaxAgeNs from the IMU sample's time.
  static constexpr int64_t kWheelAidAfterNs = 300'000'000;
  static constexpr int64_t kWheelMaxAgeNs = 200'000'000;
  // During a LiDAR gap (no sweep end for kGapOdometryAfterNs) the odometry topic carries the dead-reckoned pose
  // every kGapOdometryPeriodNs, state degraded, its covariance grown by the preintegration's noise model; after
  // kGapOdometryMaxNs without a sweep it stops (the IMU-rate pose topic goes on). Five sweep periods: a sweep
  // that is merely late (assembly, coverage wait, a busy estimator) never looks like a gap.
  static constexpr int64_t kGapOdometryAfterNs = 500'000'000;
  static constexpr int64_t kGapOdometryPeriodNs = 100'000'000;
  static constexpr int64_t kGapOdometryMaxNs = 10'000'000'000;
  // ... and only while the LiDAR is silent, no packet accepted for this long (as the receiver's idle flush), or
  // its newest sweep was refused. A sweep later than five periods with its packets still arriving (a starved
  // host) is late, not missing: dead reckoning then would refuse it (it would end before that odometry).
  static constexpr int64_t kLidarSilentNs = 200'000'000;
  // liwo mode: a sweep whose end is more than this past the newest wheel sample was optimised without wheel
  // terms (the core finds no wheel sample near it): a lio fallback, state degraded and said until wheels return.
  static constexpr int64_t kWheelSilentNs = 200'000'000;
  // Uncertainty of the tracked biases (1 sigma) for that growth: a tracked MEMS IMU's residual bias error.
  static constexpr double kBiasSigmaAccMps2 = 0.02;
  static constexpr double kBiasSigmaGyroRadps = 1e-3;

  explicit EstimatorStage(const Config& cfg);
  EstimatorStage(const EstimatorStage&) = delete;
  EstimatorStage& operator=(const EstimatorStage&) = delete;

  // The PipelineSlots::estimator callback (estimator thread only). The output's `poses` point into this object.
  EstimatorOutput operator()(const EstimatorInput& in);

  const Estimator& estimator() const { return *est_; }
  uint64_t clockResets() const { return clock_resets_; }
  uint64_t wheelFallbackSweeps() const { return wheel_fallback_sweeps_; }  // liwo sweeps without wheel data
  EstimatorState state() const { return state_; }

 private:
  void addImu(const ImuSample& s);
  void processSweep(const Sweep& sweep, EstimatorOutput& out);
  // Moves the high-rate state to `s` (one IMU step) and appends a pose when it advanced.
  void propagate(const ImuSample& s);
  OdometryOut poseOut() const;
  // The dead-reckoned odometry of a LiDAR gap, when one is due (IMU-only calls).
  void gapOdometry(EstimatorOutput& out, int64_t lidar_silent_ns);
  struct ClockTrack {
    bool seen = false;
    int64_t t_ns = 0, host_ns = 0;
  };
  // True when `t_ns` (the next time of one stream) shows a clock jump; then the estimator and the high-rate state
  // start over, and the output frame is carried over (see frame_q_).
  bool restartOnClockJump(ClockTrack& track, int64_t t_ns, int64_t host_ns, const char* what, bool forward_too);
  // An estimator-frame state in the output frame.
  NavState toOutputFrame(const NavState& x) const;
  // A [p, theta] covariance of the IMU pose as the output frame's (carried-over world, T_out_).
  Eigen::Matrix<double, 6, 6> outputCovariance(const Eigen::Matrix<double, 6, 6>& cov_imu,
                                               const Eigen::Quaterniond& q_out_imu) const;

  Config cfg_;
  std::unique_ptr<Estimator> est_;
  bool inertial_;
  EstimatorState state_ = EstimatorState::kInitialising;
  int consecutive_rejections_ = 0;
  bool have_end_ = false;  // an accepted sweep gave an end state to propagate from
  NavState hr_;            // high-rate state (propagated from the last end state)
  Eigen::Vector3d hr_gyro_ = Eigen::Vector3d::Zero();
  std::vector<ImuSample> since_end_;  // IMU samples newer than the last end state (re-propagation after a sweep)
  std::vector<OdometryOut> poses_;    // this call's high-rate poses
  int64_t last_pose_t_ns_ = INT64_MIN;
  NavState hr_end_;  // the end state the high-rate pose started from (estimator frame)
  Eigen::Matrix<double, 6, 6> end_cov_ = Eigen::Matrix<double, 6, 6>::Identity();  // its [p, theta] covariance
  Eigen::Matrix<double, 6, 6> end_twist_cov_ = Eigen::Matrix<double, 6, 6>::Identity();
  int64_t last_gap_odom_t_ns_ = 0;
  int64_t last_odom_t_ns_ = INT64_MIN;  // newest odometry stamp handed out
  std::string gap_note_;
  std::vector<WheelSample> wheel_since_end_;  // wheel samples from just before the last end state on
  std::optional<WheelSample> last_wheel_;     // newest finite wheel sample
  bool wheel_slipping_ = false;               // the last sweep's slip verdict: then the wheels are not used
  bool wheel_fallback_ = false;               // liwo: the last sweep had no wheel data (lio fallback)
  uint64_t wheel_fallback_sweeps_ = 0;        // such sweeps since start
  std::string wheel_note_;
  ClockTrack imu_clock_, sweep_clock_;
  uint64_t clock_resets_ = 0;
  // Output frame <- estimator frame: identity until a restart; then chosen at the fresh estimator's first end
  // state so that it continues from the last pose published before the restart (position, and yaw only when
  // gravity fixes roll and pitch), instead of starting over at the origin.
  Eigen::Isometry3d T_out_ = Eigen::Isometry3d::Identity();  // the published frame on the IMU (dds.output_frame)
  Eigen::Quaterniond frame_q_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d frame_p_ = Eigen::Vector3d::Zero();
  std::optional<NavState> last_end_;  // estimator frame
  std::optional<NavState> carry_;     // output frame: the last pose before a restart, until the next end state
  std::string reset_note_;
};

}  // namespace liwo::daemon
