#include "liwo/core/static_init.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <optional>

namespace liwo {
namespace {

std::string fmt2(const char* what, double value, double limit) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "%s %.4g > %.4g", what, value, limit);
  return buf;
}

}  // namespace

std::optional<StaticInitializer::Drive> StaticInitializer::steadyDrive(double gyro_mean_radps) const {
  if (imu_.size() < 2 || wheel_.size() < 4) return std::nullopt;
  const int64_t t0 = imu_.front().t_ns, t1 = imu_.back().t_ns, mid = t0 + (t1 - t0) / 2;
  // The wheels must cover the IMU window (first sample at most 10 % late, last at most 10 % early).
  const int64_t slack = config_.window_ns / 10;
  if (wheel_.front().t_ns > t0 + slack || wheel_.back().t_ns < t1 - slack) return std::nullopt;
  double sum[2] = {0.0, 0.0}, tsum[2] = {0.0, 0.0};
  int n[2] = {0, 0};
  for (const WheelSample& w : wheel_) {
    if (w.t_ns < t0 - slack) continue;
    const double v = w.speedMps();
    if (std::min(w.left_mps, w.right_mps) < config_.min_moving_speed_mps) return std::nullopt;  // forward only
    const int h = w.t_ns < mid ? 0 : 1;
    sum[h] += v;
    tsum[h] += 1e-9 * static_cast<double>(w.t_ns - t0);
    ++n[h];
  }
  if (n[0] < 2 || n[1] < 2) return std::nullopt;
  const double v0 = sum[0] / n[0], v1 = sum[1] / n[1];
  const double dt = tsum[1] / n[1] - tsum[0] / n[0];
  if (dt <= 0.0) return std::nullopt;
  Drive d;
  d.speed_mps = (sum[0] + sum[1]) / (n[0] + n[1]);
  d.acc_mps2 = (v1 - v0) / dt;
  if (std::abs(d.acc_mps2) > config_.max_moving_acc_mps2 || gyro_mean_radps > config_.max_moving_gyro_mean_radps)
    return std::nullopt;
  // The velocity at the window's end (the state's time), from the mean and the acceleration.
  d.speed_mps += d.acc_mps2 * (1e-9 * static_cast<double>(t1 - t0) - (tsum[0] + tsum[1]) / (n[0] + n[1]));
  return d;
}

void StaticInitializer::addWheel(const WheelSample& s) {
  if (status_ == StaticInitStatus::kDone) return;
  if (!std::isfinite(s.left_mps) || !std::isfinite(s.right_mps) ||
      (!wheel_.empty() && s.t_ns <= wheel_.back().t_ns)) {
    ++rejected_;
    return;
  }
  wheel_.push_back(s);
  while (wheel_.size() > 1 && wheel_.front().t_ns < s.t_ns - config_.window_ns) wheel_.pop_front();
}

void StaticInitializer::addImu(const ImuSample& s) {
  if (status_ == StaticInitStatus::kDone) return;
  if (!s.acc_mps2.allFinite() || !s.gyro_radps.allFinite() || (!imu_.empty() && s.t_ns <= imu_.back().t_ns)) {
    ++rejected_;
    return;
  }
  imu_.push_back(s);
  // Keep exactly one window of history: a motion inside it keeps us waiting until it has slid out.
  while (imu_.size() > 1 && imu_.front().t_ns < s.t_ns - config_.window_ns) imu_.pop_front();
  evaluate();
}

void StaticInitializer::evaluate() {
  const double n = static_cast<double>(imu_.size());
  Eigen::Vector3d acc_sum = Eigen::Vector3d::Zero(), gyro_sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_sq = Eigen::Vector3d::Zero();
  double norm_sum = 0.0, norm_sq = 0.0;
  for (const ImuSample& s : imu_) {
    acc_sum += s.acc_mps2;
    gyro_sum += s.gyro_radps;
    gyro_sq += s.gyro_radps.cwiseAbs2();
    const double a = s.acc_mps2.norm();
    norm_sum += a;
    norm_sq += a * a;
  }
  const Eigen::Vector3d acc_mean = acc_sum / n, gyro_mean = gyro_sum / n;
  const double norm_mean = norm_sum / n;
  const double acc_norm_std = std::sqrt(std::max(0.0, norm_sq / n - norm_mean * norm_mean));
  const double gyro_std = (gyro_sq / n - gyro_mean.cwiseAbs2()).cwiseMax(0.0).cwiseSqrt().maxCoeff();
  double max_wheel = 0.0;
  for (const WheelSample& w : wheel_) {
    if (w.t_ns >= imu_.front().t_ns)
      max_wheel = std::max({max_wheel, std::abs(w.left_mps), std::abs(w.right_mps)});
  }
  const std::optional<Drive> drive = config_.allow_moving ? steadyDrive(gyro_mean.norm()) : std::nullopt;
  const bool moving_start = drive && max_wheel > config_.max_wheel_speed_mps;  // else a standstill

  // Motion criteria first: any of them means we wait for the window to become still.
  if (imu_.size() >= 10) {
    std::string moving;
    if (acc_norm_std > config_.max_acc_norm_std_mps2) {
      moving = fmt2("acc norm std (m/s^2)", acc_norm_std, config_.max_acc_norm_std_mps2);
    } else if (gyro_std > config_.max_gyro_std_radps) {
      moving = fmt2("gyro std (rad/s)", gyro_std, config_.max_gyro_std_radps);
    } else if (gyro_mean.norm() > config_.max_gyro_mean_radps) {
      moving = fmt2("mean gyro (rad/s)", gyro_mean.norm(), config_.max_gyro_mean_radps);
    } else if (std::abs(acc_mean.norm() - config_.gravity_mps2) > config_.max_acc_norm_error_mps2) {
      moving = fmt2("| |acc| - g | (m/s^2)", std::abs(acc_mean.norm() - config_.gravity_mps2),
                    config_.max_acc_norm_error_mps2);
    } else if (max_wheel > config_.max_wheel_speed_mps && !drive) {
      moving = fmt2("wheel speed (m/s)", max_wheel, config_.max_wheel_speed_mps);
    }
    if (!moving.empty()) {
      status_ = StaticInitStatus::kWaitingForStandstill;
      reason_ = "moving: " + moving;
      return;
    }
  }
  const int64_t span = imu_.back().t_ns - imu_.front().t_ns;
  if (span < config_.window_ns - config_.window_ns / 100 ||
      static_cast<int>(imu_.size()) < config_.min_imu_samples) {
    status_ = StaticInitStatus::kCollecting;
    char buf[120];
    std::snprintf(buf, sizeof(buf), "still for %.2f of %.2f s (%zu samples)", 1e-9 * static_cast<double>(span),
                  1e-9 * static_cast<double>(config_.window_ns), imu_.size());
    reason_ = buf;
    return;
  }

  StaticInitResult r;
  // "Up" in the IMU frame: the mean specific force, less the vehicle's own acceleration on a moving start.
  const Eigen::Matrix3d R_iw = config_.T_imu_wheel.linear();
  const Eigen::Vector3d up =
      moving_start ? (acc_mean - R_iw * Eigen::Vector3d(drive->acc_mps2, 0.0, 0.0)).eval() : acc_mean;
  r.moving = moving_start;
  const double a_norm = up.norm();
  const double g = config_.gravity_from_norm ? a_norm : config_.gravity_mps2;
  const double roll = std::atan2(up.y(), up.z());
  const double pitch = std::atan2(-up.x(), std::hypot(up.y(), up.z()));
  r.state.t_ns = imu_.back().t_ns;
  r.state.q = Eigen::Quaterniond(Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
  r.state.bg = gyro_mean;
  r.state.ba = config_.gravity_from_norm ? Eigen::Vector3d::Zero() : ((a_norm - g) / a_norm * up).eval();
  if (moving_start) r.state.v = r.state.q * (R_iw * Eigen::Vector3d(drive->speed_mps, 0.0, 0.0));
  r.gravity_w = Eigen::Vector3d(0, 0, -g);
  r.acc_norm_std_mps2 = acc_norm_std;
  r.gyro_std_radps = gyro_std;
  r.imu_samples = static_cast<int>(imu_.size());
  r.wheel_samples = static_cast<int>(wheel_.size());
  result_ = r;
  status_ = StaticInitStatus::kDone;
  reason_.clear();
}

}  // namespace liwo
