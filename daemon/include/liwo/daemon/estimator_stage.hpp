#pragma once
// The pipeline's estimator slot: owns the core Estimator (CLOCK_MONOTONIC for its time budget and stage
// timings), feeds it every IMU/wheel sample, runs it on each sweep, and turns its results into what liwod
// publishes: sweep odometry with covariances, the estimator state, and a high-rate pose propagated with each IMU
// sample from the last sweep's end state (bias-corrected, with the estimator's gravity).
#include <cstdint>
#include <liwo/core/estimator.hpp>
#include <liwo/daemon/config.hpp>
#include <liwo/daemon/pipeline.hpp>
#include <vector>

namespace liwo::daemon {

class EstimatorStage {
 public:
  // After this many consecutive refused sweeps (solver failures, bad input) while tracking the state is "lost".
  static constexpr int kLostAfterRejections = 5;

  explicit EstimatorStage(const Config& cfg);
  EstimatorStage(const EstimatorStage&) = delete;
  EstimatorStage& operator=(const EstimatorStage&) = delete;

  // The PipelineSlots::estimator callback (estimator thread only). The output's `poses` point into this object.
  EstimatorOutput operator()(const EstimatorInput& in);

  const Estimator& estimator() const { return est_; }
  EstimatorState state() const { return state_; }

 private:
  void addImu(const ImuSample& s);
  void processSweep(const Sweep& sweep, EstimatorOutput& out);
  // Moves the high-rate state to `s` (one IMU step) and appends a pose when it advanced.
  void propagate(const ImuSample& s);
  OdometryOut poseOut() const;

  Config cfg_;
  Estimator est_;
  bool inertial_;
  EstimatorState state_ = EstimatorState::kInitialising;
  int consecutive_rejections_ = 0;
  bool have_end_ = false;  // an accepted sweep gave an end state to propagate from
  NavState hr_;            // high-rate state (propagated from the last end state)
  Eigen::Vector3d hr_gyro_ = Eigen::Vector3d::Zero();
  std::vector<ImuSample> since_end_;  // IMU samples newer than the last end state (re-propagation after a sweep)
  std::vector<OdometryOut> poses_;    // this call's high-rate poses
  int64_t last_pose_t_ns_ = INT64_MIN;
};

}  // namespace liwo::daemon
