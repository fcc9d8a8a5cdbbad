#include "liwo/core/wheel_observation.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "liwo/core/so3.hpp"
#include "liwo/core/wheel_slip.hpp"

namespace liwo {

bool removeInformation(const Matrix30d& H, const Vector30d& g, const Matrix30d& H_part, const Vector30d& g_part,
                       const std::array<bool, 10>& free_blocks, const StateBlocks& b, const StateBlocks& e,
                       StateBlocks& b_out, StateBlocks& e_out, Matrix30d* covariance) {
  Matrix30d A = H - H_part;
  Vector30d r = g - g_part;
  for (int i = 0; i < kLmDim; ++i) {  // decouple the held blocks: no step there
    if (free_blocks[static_cast<std::size_t>(i / 3)]) continue;
    A.row(i).setZero();
    A.col(i).setZero();
    A(i, i) = 1.0;
    r(i) = 0.0;
  }
  const Eigen::LLT<Matrix30d> llt(A);
  if (llt.info() != Eigen::Success) return false;
  const Vector30d dx = -llt.solve(r);
  if (!dx.allFinite()) return false;
  lmPlus(b, e, dx, free_blocks, b_out, e_out);
  if (covariance) {
    *covariance = llt.solve(Matrix30d::Identity());
    for (int i = 0; i < kLmDim; ++i)
      if (!free_blocks[static_cast<std::size_t>(i / 3)]) covariance->row(i).setZero(), covariance->col(i).setZero();
  }
  return true;
}

namespace {

// [travel of the wheel-frame origin (the chord lengthened to the arc of the turn), gyro turn about the wheel z axis
// at end.bg] over the preintegration window.
Eigen::Vector2d travelAndYaw(const NavState& begin, const NavState& end, const Preintegration& preint) {
  const Eigen::Isometry3d& T_ok = preint.T_imu_wheel();
  const double yaw = T_ok.linear().col(2).dot(so3::logQ(preint.delta().correctedGamma(end.bg)));
  const Eigen::Vector3d d_w = (end.p + end.q * T_ok.translation()) - (begin.p + begin.q * T_ok.translation());
  const Eigen::Vector3d d_k = T_ok.linear().transpose() * (begin.q.conjugate() * d_w);  // in the begin wheel frame
  const double half = 0.5 * yaw;  // a turn of psi shortens the chord to the arc times sinc(psi / 2)
  const double sinc = std::abs(half) > 1e-6 ? std::sin(half) / half : 1.0;
  return {std::copysign(d_k.norm() / sinc, d_k.x()), yaw};
}

}  // namespace

WheelCalibrationObservation wheelCalibrationObservation(const NavState& begin, const NavState& end,
                                                        const Preintegration& preint,
                                                        std::span<const WheelSample> raw_wheel,
                                                        double track_width_m, int64_t max_gap_ns) {
  WheelCalibrationObservation obs;
  obs.t_ns = preint.tEndNs();
  obs.track_width_m = track_width_m;
  const std::optional<Eigen::Vector2d> lr = wheelTravelM(raw_wheel, preint.tBeginNs(), preint.tEndNs(), max_gap_ns);
  if (!lr || !preint.stats().valid) return obs;
  const Eigen::Vector2d dy = travelAndYaw(begin, end, preint);
  obs.travel_m = dy(0);
  obs.yaw_rad = dy(1);
  obs.left_int_m = (*lr)(0);
  obs.right_int_m = (*lr)(1);
  obs.valid = dy.allFinite();
  return obs;
}

WheelCalibrationObservation observeWithoutWheels(WheelShareWorkspace& ws, const Matrix30d& H, const Vector30d& g,
                                                 const std::array<bool, 10>& free_blocks, const StateBlocks& b,
                                                 const StateBlocks& e, const NavState& prev_end,
                                                 Preintegration& preint, const std::optional<WheelSample>& wheel_b,
                                                 const std::optional<WheelSample>& wheel_e,
                                                 const InertialTermsConfig& inertial,
                                                 std::span<const WheelSample> raw_wheel, double track_width_m,
                                                 int64_t max_gap_ns) {
  double cost = 0.0;
  ws.lm.clear();
  addInertialWheelTerms(ws.terms, b, e, prev_end, &preint, wheel_b, wheel_e, Mode::kLiwo, inertial);
  bool ok = ws.lm.linearize(b, e, ws.H_liwo, ws.g_liwo, cost);
  Matrix15d& loose = ws.loose_consistency;
  loose = inertial.consistency_covariance;
  loose.block<3, 15>(6, 0).setZero();
  loose.block<15, 3>(0, 6).setZero();
  loose.block<3, 3>(6, 6) = Eigen::Matrix3d::Identity() * 1e6;  // (1000 m/s)^2: no velocity memory
  ws.lm.clear();
  addInertialWheelTerms(ws.terms, b, e, prev_end, &preint, wheel_b, wheel_e, Mode::kLio, inertial, &loose);
  ok = ok && ws.lm.linearize(b, e, ws.H_lio, ws.g_lio, cost);
  StateBlocks b_nw, e_nw;
  if (!ok ||
      !removeInformation(H, g, ws.H_liwo - ws.H_lio, ws.g_liwo - ws.g_lio, free_blocks, b, e, b_nw, e_nw, &ws.P))
    return {};
  WheelCalibrationObservation obs =
      wheelCalibrationObservation(b_nw.toState(), e_nw.toState(), preint, raw_wheel, track_width_m, max_gap_ns);
  if (!obs.valid) return obs;
  // Variances of [D, Psi] from the wheel-free solution's covariance, J P J^T with J by central differences.
  Eigen::Matrix<double, 2, kLmDim> J = Eigen::Matrix<double, 2, kLmDim>::Zero();
  constexpr double kStep = 1e-6;
  for (int i = 0; i < kLmDim; ++i) {
    if (!free_blocks[static_cast<std::size_t>(i / 3)]) continue;
    Vector30d dx = Vector30d::Zero();
    StateBlocks bp, ep, bm, em;
    dx(i) = kStep;
    lmPlus(b_nw, e_nw, dx, free_blocks, bp, ep);
    dx(i) = -kStep;
    lmPlus(b_nw, e_nw, dx, free_blocks, bm, em);
    J.col(i) = (travelAndYaw(bp.toState(), ep.toState(), preint) - travelAndYaw(bm.toState(), em.toState(), preint)) /
               (2.0 * kStep);
  }
  const Eigen::Matrix2d V = J * ws.P * J.transpose();
  obs.travel_var_m2 = V(0, 0);
  obs.yaw_var_rad2 = V(1, 1);
  obs.valid = V.allFinite();
  if (std::getenv("LIWO_DEBUG_CAL"))
    std::fprintf(stderr, "CAL %lld %lld %.5f %.5f %.5f %.6f %.3g %.3g\n", (long long)preint.tBeginNs(),
                 (long long)preint.tEndNs(), obs.travel_m, obs.left_int_m, obs.right_int_m, obs.yaw_rad,
                 obs.travel_var_m2, obs.yaw_var_rad2);
  return obs;
}

}  // namespace liwo
