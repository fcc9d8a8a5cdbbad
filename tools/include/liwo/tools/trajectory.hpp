#pragma once
// Trajectories for evaluation: TUM text files (t x y z qx qy qz qw), time association of an estimate with the
// ground truth, and the closed-form Umeyama alignment (SE(3) or Sim(3)) of the two.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace liwo::eval {

// Pose of the body in the world at time t_s: p_world = q * p_body + p.
struct StampedPose {
  double t_s = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
};
using Trajectory = std::vector<StampedPose>;

// Parses TUM text. Blank lines and '#' comments are skipped; fields are separated by blanks (commas accepted).
// Throws text::ParseError "NAME:LINE: ..." for a line that is not 8 finite numbers, a zero quaternion, or a time
// that does not strictly increase; quaternions of non-unit norm are normalised. `name` is used in messages.
Trajectory parseTum(std::string_view text, const std::string& name);

// readTum: parseTum of a file; also throws when the file is missing or holds no pose.
Trajectory readTum(const std::filesystem::path& path);

// Writes TUM text (9 decimals; a header comment). Throws std::runtime_error when the file cannot be written.
void writeTum(const std::filesystem::path& path, const Trajectory& traj);

// The ground truth interpolated at the estimate's times: pairs (gt[k], est[k]) share t_s.
struct Association {
  Trajectory gt;
  Trajectory est;
  std::vector<std::size_t> est_index;  // index in the input estimate of each pair
  std::size_t unmatched = 0;           // estimate poses outside the GT time span or inside a GT gap > max_gap_s
};

// For every estimate pose, lerp/slerp the ground truth between its two neighbours in time. A pose is unmatched
// when it lies outside [gt.front().t_s, gt.back().t_s] (with 1 us tolerance) or when those neighbours are more
// than max_gap_s apart. Both inputs must be sorted by time (readTum guarantees it).
Association associate(const Trajectory& gt, const Trajectory& est, double max_gap_s);

enum class AlignMode { kNone, kSE3, kSim3 };
// "none", "se3", "sim3" (case-sensitive); throws std::invalid_argument for anything else.
AlignMode parseAlignMode(std::string_view s);
const char* toString(AlignMode m);

// dst ≈ scale * R * src + t.
struct Alignment {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double scale = 1.0;
};

// Umeyama (1991) least-squares fit of dst ≈ s R src + t, closed form via the SVD of the cross-covariance, with
// the sign fix that keeps det(R) = +1 (never a reflection). Degenerate inputs get the best defined answer:
// no point -> identity; one point or all src points equal -> R = I, s = 1, t = mean(dst) - mean(src); collinear or
// coplanar points -> one of the equally good rotations. with_scale=false fixes s = 1 (SE(3)).
Alignment umeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                  bool with_scale);

// Aligns est onto gt (paired, equal sizes) with the given mode; kNone gives the identity.
Alignment align(const Trajectory& gt, const Trajectory& est, AlignMode mode);

// Applies the alignment to every pose: p' = s R p + t, q' = R q.
Trajectory transformed(const Trajectory& traj, const Alignment& a);

// Length of the path through the positions (m).
double pathLength(const Trajectory& traj);

}  // namespace liwo::eval
