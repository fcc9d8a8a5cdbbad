#pragma once
// What one liwo sweep tells the online wheel calibration (wheel_calibration.hpp), from a solution the wheels did
// not shape. The solved travel follows the wheels (their velocity rows and eta pin the forward speed sweep after
// sweep), so it would only confirm whatever scale they have. Removing their information from the final
// Gauss-Newton system and taking one step from the optimum gives, to first order, the solution of LiDAR + IMU alone:
//   H_nw = H - H_w,  g_nw = g - g_w,  x_nw = x* ⊕ (-H_nw^-1 g_nw)
// with (H_w, g_w) the wheel terms' share: the liwo inertial terms minus the lio ones (eta rows, wheel velocity, yaw
// rate). Needs no second solve: the inertial terms are a handful of small factors.
#include <array>
#include <cstdint>
#include <optional>
#include <span>

#include "liwo/core/lm_solver.hpp"
#include "liwo/core/preintegration.hpp"
#include "liwo/core/types.hpp"
#include "liwo/core/wheel_calibration.hpp"

namespace liwo {

// x_nw of the header and, if `covariance` is given, its tangent covariance H_nw^-1 (held blocks: 0); false if H_nw
// is not positive definite on the free blocks or the step is not finite.
bool removeInformation(const Matrix30d& H, const Vector30d& g, const Matrix30d& H_part, const Vector30d& g_part,
                       const std::array<bool, 10>& free_blocks, const StateBlocks& b, const StateBlocks& e,
                       StateBlocks& b_out, StateBlocks& e_out, Matrix30d* covariance = nullptr);

// The calibration's observation of the sweep [begin, end] (states of the IMU frame): travel of the wheel-frame
// origin (the chord, lengthened to the arc of the turn), the gyro turn about the wheel z axis at end.bg, and the
// raw wheel integrals over the same interval. valid = false when the raw wheels do not cover it. The variances are
// left at 0 (observeWithoutWheels fills them from the solution's covariance).
WheelCalibrationObservation wheelCalibrationObservation(const NavState& begin, const NavState& end,
                                                        const Preintegration& preint,
                                                        std::span<const WheelSample> raw_wheel,
                                                        double track_width_m, int64_t max_gap_ns);

// Buffers of observeWithoutWheels, kept across sweeps (no allocation once warm).
struct WheelShareWorkspace {
  LmProblem lm;
  LmInertialTerms terms{lm};
  Matrix30d H_liwo, H_lio, P;
  Vector30d g_liwo, g_lio;
  Matrix15d loose_consistency;
};

// The whole step for one liwo sweep solved at (b, e) with final system (H, g): the wheel share is the liwo inertial
// terms minus the lio ones whose velocity prior from the previous sweep is loosened (that velocity was pinned by
// the wheels as well and would carry their old scale in); removed; then the observation of the result. valid =
// false when any of it fails. `preint` may be re-propagated (as addInertialWheelTerms does).
WheelCalibrationObservation observeWithoutWheels(WheelShareWorkspace& ws, const Matrix30d& H, const Vector30d& g,
                                                 const std::array<bool, 10>& free_blocks, const StateBlocks& b,
                                                 const StateBlocks& e, const NavState& prev_end,
                                                 Preintegration& preint, const std::optional<WheelSample>& wheel_b,
                                                 const std::optional<WheelSample>& wheel_e,
                                                 const InertialTermsConfig& inertial,
                                                 std::span<const WheelSample> raw_wheel, double track_width_m,
                                                 int64_t max_gap_ns);

}  // namespace liwo
