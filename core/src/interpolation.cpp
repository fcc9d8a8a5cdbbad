#include "liwo/core/interpolation.hpp"

#include <algorithm>

namespace liwo {

double sweepFraction(const SweepState& s, int64_t t_ns) {
  const int64_t span = s.end.t_ns - s.begin.t_ns;
  if (span <= 0) return 0.0;
  const double a = static_cast<double>(t_ns - s.begin.t_ns) / static_cast<double>(span);
  return std::clamp(a, 0.0, 1.0);
}

Eigen::Isometry3d interpolatePose(const SweepState& s, int64_t t_ns) {
  const double a = sweepFraction(s, t_ns);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = s.begin.q.slerp(a, s.end.q).toRotationMatrix();
  T.translation() = (1.0 - a) * s.begin.p + a * s.end.p;
  return T;
}

NavState interpolateState(const SweepState& s, int64_t t_ns) {
  const double a = sweepFraction(s, t_ns);
  NavState x;
  x.t_ns = t_ns;
  x.p = (1.0 - a) * s.begin.p + a * s.end.p;
  x.q = s.begin.q.slerp(a, s.end.q).normalized();
  x.v = (1.0 - a) * s.begin.v + a * s.end.v;
  x.ba = (1.0 - a) * s.begin.ba + a * s.end.ba;
  x.bg = (1.0 - a) * s.begin.bg + a * s.end.bg;
  return x;
}

}  // namespace liwo
