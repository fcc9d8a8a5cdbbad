#pragma once
// Paper eq. (3): the state of a point inside a sweep, interpolated between the sweep's begin and end states.
#include "liwo/core/types.hpp"

namespace liwo {

// Fraction alpha = (t - t_b) / (t_e - t_b) of time t in the sweep, clamped to [0, 1]; 0 for an empty interval.
double sweepFraction(const SweepState& s, int64_t t_ns);

// The IMU pose at time t_ns: lerp of positions, slerp of rotations (the point-pose of eq. 3 / eq. 10).
Eigen::Isometry3d interpolatePose(const SweepState& s, int64_t t_ns);

// The full state at t_ns: position, velocity and biases lerped, rotation slerped.
NavState interpolateState(const SweepState& s, int64_t t_ns);

}  // namespace liwo
