// TUM parsing, time association and Umeyama alignment against hand-computed cases.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "liwo/tools/line_parser.hpp"
#include "liwo/tools/trajectory.hpp"
#include "test_data.hpp"

namespace liwo::eval {
namespace {

std::string errorOf(const std::string& text) {
  try {
    parseTum(text, "x.tum");
  } catch (const text::ParseError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Tum, ParsesCommentsBlankLinesCrlfAndNormalisesQuaternions) {
  const std::string text =
      "# header\n"
      "\n"
      "1.0 1 2 3 0 0 0 1\r\n"
      "   # indented comment\n"
      "2.5,4,5,6,0,0,0,2\n"  // commas accepted, quaternion of norm 2
      "3 0 0 0 0 0 1 1\n";
  const Trajectory t = parseTum(text, "x.tum");
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0].t_s, 1.0);
  EXPECT_EQ(t[0].p, Eigen::Vector3d(1, 2, 3));
  EXPECT_DOUBLE_EQ(t[1].t_s, 2.5);
  EXPECT_DOUBLE_EQ(t[1].q.w(), 1.0);
  EXPECT_NEAR(t[2].q.norm(), 1.0, 1e-15);
  EXPECT_NEAR(t[2].q.z(), std::sqrt(0.5), 1e-15);
}

TEST(Tum, GarbageLinesNameFileAndLine) {
  EXPECT_NE(errorOf("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\nhello world\n").find("x.tum:3:"), std::string::npos);
  EXPECT_NE(errorOf("1 0 0 0 0 0 0 1\n2 0 0 nan 0 0 0 1\n").find("x.tum:2: column 4"), std::string::npos);
  EXPECT_NE(errorOf("1 0 0 0 0 0 0 inf\n").find("x.tum:1:"), std::string::npos);
  EXPECT_NE(errorOf("1 0 0 0 0 0 0\n").find("expected 8 fields"), std::string::npos);
  EXPECT_NE(errorOf("1 0 0 0 0 0 0 1 9\n").find("got 9"), std::string::npos);
  EXPECT_NE(errorOf("1 0 0 0 0 0 0 1x\n").find("x.tum:1:"), std::string::npos);
  EXPECT_NE(errorOf("1 0 0 0 0 0 0 0\n").find("zero norm"), std::string::npos);
  EXPECT_NE(errorOf("1,,0 0 0 0 0 1\n").find("x.tum:1:"), std::string::npos);
}

TEST(Tum, HugeQuaternionComponentsNormaliseWithoutOverflow) {
  // Found by tum_fuzz: |q|^2 of components near 1e200 overflowed to inf and the pose became NaN.
  const liwo::eval::Trajectory t = liwo::eval::parseTum("1 0 0 0 0 0 1e200 1e200\n", "x.tum");
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR(t[0].q.norm(), 1.0, 1e-12);
  EXPECT_NEAR(t[0].q.z(), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(t[0].q.w(), std::sqrt(0.5), 1e-12);
}

TEST(Tum, NonIncreasingTimeIsAnError) {
  const std::string e = errorOf("1 0 0 0 0 0 0 1\n\n2 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n");
  EXPECT_NE(e.find("x.tum:4:"), std::string::npos) << e;
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_NE(errorOf("5 0 0 0 0 0 0 1\n4 0 0 0 0 0 0 1\n").find("x.tum:2:"), std::string::npos);
}

TEST(Tum, MissingAndEmptyFilesAreErrors) {
  const auto dir = std::filesystem::temp_directory_path() / "liwo_tools_trajectory_test";
  std::filesystem::create_directories(dir);
  EXPECT_THROW(readTum(dir / "does_not_exist.tum"), text::ParseError);
  { std::ofstream(dir / "empty.tum") << "# only a comment\n"; }
  try {
    readTum(dir / "empty.tum");
    FAIL() << "no throw";
  } catch (const text::ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("no pose"), std::string::npos);
  }
}

TEST(Tum, WriteReadRoundTrip) {
  const auto path = std::filesystem::temp_directory_path() / "liwo_tools_trajectory_roundtrip.tum";
  Trajectory t;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(1, 2, 3).normalized()));
    t.push_back({1.7e9 + 0.1 * i, Eigen::Vector3d(i * 1.25, -0.5 * i, 0.001 * i), q});
  }
  writeTum(path, t);
  const Trajectory r = readTum(path);
  ASSERT_EQ(r.size(), t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    EXPECT_NEAR(r[i].t_s, t[i].t_s, 1e-6);
    EXPECT_NEAR((r[i].p - t[i].p).norm(), 0.0, 1e-8);
    EXPECT_NEAR(r[i].q.angularDistance(t[i].q), 0.0, 1e-8);
  }
  EXPECT_THROW(writeTum("/nonexistent_dir_liwo/x.tum", t), std::runtime_error);
}

// A pose at t_s (identity rotation); explicit because `{}` would leave Eigen members uninitialised.
StampedPose at(double t_s, const Eigen::Vector3d& p = Eigen::Vector3d::Zero()) {
  StampedPose s;
  s.t_s = t_s;
  s.p = p;
  return s;
}

Trajectory line(int n, double dt, double speed) {
  Trajectory t;
  for (int i = 0; i < n; ++i) t.push_back(at(i * dt, Eigen::Vector3d(speed * i * dt, 0, 0)));
  return t;
}

TEST(Associate, InterpolatesPositionAndRotationBetweenNeighbours) {
  Trajectory gt = {
      {0.0, Eigen::Vector3d(0, 0, 0), Eigen::Quaterniond::Identity()},
      {1.0, Eigen::Vector3d(2, 4, 6), Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()))}};
  Trajectory est = {at(0.25), at(1.0)};
  const Association a = associate(gt, est, 2.0);
  ASSERT_EQ(a.gt.size(), 2u);
  EXPECT_EQ(a.unmatched, 0u);
  EXPECT_NEAR((a.gt[0].p - Eigen::Vector3d(0.5, 1.0, 1.5)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(a.gt[0].q).angle(), 0.25, 1e-12);  // slerp: a quarter of the 1 rad turn
  EXPECT_NEAR(Eigen::AngleAxisd(a.gt[1].q).angle(), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(a.gt[0].t_s, 0.25);
  EXPECT_EQ(a.est_index[1], 1u);
}

TEST(Associate, CountsPosesOutsideTheSpanOrInAGap) {
  Trajectory gt = line(11, 0.1, 1.0);               // 0.0 .. 1.0 s
  gt.push_back(at(3.0, Eigen::Vector3d(3, 0, 0)));  // a 2 s gap after 1.0 s
  gt.push_back(at(3.1, Eigen::Vector3d(3.1, 0, 0)));
  Trajectory est = {at(-0.5), at(0.05), at(0.55), at(2.0), at(3.0), at(3.05), at(3.1000001), at(4.0)};
  const Association a = associate(gt, est, 0.5);
  EXPECT_EQ(a.unmatched, 3u);  // -0.5 (before), 2.0 (in the gap), 4.0 (after)
  ASSERT_EQ(a.gt.size(), 5u);
  EXPECT_EQ(a.est_index, (std::vector<std::size_t>{1, 2, 4, 5, 6}));
  EXPECT_NEAR(a.gt[0].p.x(), 0.05, 1e-12);
  EXPECT_NEAR(a.gt[1].p.x(), 0.55, 1e-12);
  EXPECT_NEAR(a.gt[2].p.x(), 3.0, 1e-12);  // exactly on a sample after the gap
  EXPECT_NEAR(a.gt[3].p.x(), 3.05, 1e-12);
  EXPECT_NEAR(a.gt[4].p.x(), 3.1, 1e-12);  // within the 1 us tolerance of the last sample
  EXPECT_EQ(associate({}, est, 1.0).unmatched, est.size());
}

std::vector<Eigen::Vector3d> randomPoints(int n, unsigned seed, bool planar = false) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(u(rng), u(rng), planar ? 0.0 : u(rng));
  return pts;
}

std::vector<Eigen::Vector3d> apply(const std::vector<Eigen::Vector3d>& pts, double s, const Eigen::Matrix3d& R,
                                   const Eigen::Vector3d& t) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& p : pts) out.push_back(s * R * p + t);
  return out;
}

const Eigen::Matrix3d kR = Eigen::AngleAxisd(2.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
const Eigen::Vector3d kT(12.0, -7.5, 3.25);

TEST(Umeyama, RecoversAKnownRigidTransformExactly) {
  const auto src = randomPoints(50, 1);
  const Alignment a = umeyama(src, apply(src, 1.0, kR, kT), false);
  EXPECT_NEAR((a.R - kR).norm(), 0.0, 1e-12);
  EXPECT_NEAR((a.t - kT).norm(), 0.0, 1e-10);
  EXPECT_DOUBLE_EQ(a.scale, 1.0);
}

TEST(Umeyama, RecoversSim3Scale) {
  const auto src = randomPoints(30, 2);
  const Alignment a = umeyama(src, apply(src, 2.5, kR, kT), true);
  EXPECT_NEAR(a.scale, 2.5, 1e-12);
  EXPECT_NEAR((a.R - kR).norm(), 0.0, 1e-12);
  EXPECT_NEAR((a.t - kT).norm(), 0.0, 1e-10);
  // SE(3) on scaled data keeps s = 1 and still finds the rotation.
  const Alignment b = umeyama(src, apply(src, 2.5, kR, kT), false);
  EXPECT_DOUBLE_EQ(b.scale, 1.0);
  EXPECT_NEAR((b.R - kR).norm(), 0.0, 1e-12);
}

TEST(Umeyama, PlanarPointsAreRecoveredExactly) {
  // A vehicle trajectory on flat ground: rank-2 covariance, the case where the reflection fix matters.
  const auto src = randomPoints(40, 3, true);
  const Alignment a = umeyama(src, apply(src, 1.0, kR, kT), false);
  EXPECT_NEAR((a.R - kR).norm(), 0.0, 1e-10);
  EXPECT_NEAR((a.t - kT).norm(), 0.0, 1e-9);
  EXPECT_NEAR(a.R.determinant(), 1.0, 1e-12);
}

TEST(Umeyama, NeverReturnsAReflection) {
  auto src = randomPoints(20, 4);
  auto dst = src;
  for (auto& p : dst) p.x() = -p.x();  // a mirror image: the best proper rotation, not the mirror
  const Alignment a = umeyama(src, dst, true);
  EXPECT_NEAR(a.R.determinant(), 1.0, 1e-12);
  EXPECT_NEAR((a.R * a.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
}

TEST(Umeyama, DegenerateInputs) {
  const Alignment none = umeyama({}, {}, true);
  EXPECT_TRUE(none.R.isIdentity());
  EXPECT_TRUE(none.t.isZero());
  const Alignment one = umeyama({Eigen::Vector3d(1, 2, 3)}, {Eigen::Vector3d(4, 4, 4)}, true);
  EXPECT_TRUE(one.R.isIdentity());
  EXPECT_DOUBLE_EQ(one.scale, 1.0);
  EXPECT_NEAR((one.t - Eigen::Vector3d(3, 2, 1)).norm(), 0.0, 1e-15);
  const std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 1, 1));
  EXPECT_TRUE(umeyama(same, apply(same, 1.0, kR, kT), true).R.isIdentity());
  // Collinear: rotation about the line is free, but the fit must still map every point exactly.
  std::vector<Eigen::Vector3d> col;
  for (int i = 0; i < 10; ++i) col.emplace_back(i, 2.0 * i, -1.0 * i);
  const auto dst = apply(col, 3.0, kR, kT);
  const Alignment c = umeyama(col, dst, true);
  EXPECT_NEAR(c.scale, 3.0, 1e-12);
  EXPECT_NEAR(c.R.determinant(), 1.0, 1e-12);
  for (std::size_t i = 0; i < col.size(); ++i)
    EXPECT_NEAR((c.scale * c.R * col[i] + c.t - dst[i]).norm(), 0.0, 1e-9);
  EXPECT_THROW(umeyama(col, {}, true), std::invalid_argument);
}

TEST(Align, TransformedMapsEstimateOntoGroundTruth) {
  Trajectory est;
  const auto pts = randomPoints(15, 5);
  for (std::size_t i = 0; i < pts.size(); ++i)
    est.push_back({double(i), pts[i], Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()))});
  Alignment truth{kR, kT, 0.5};
  const Trajectory gt = transformed(est, truth);
  EXPECT_NEAR(gt[3].q.angularDistance(Eigen::Quaterniond(kR) * est[3].q), 0.0, 1e-12);
  const Alignment a = align(gt, est, AlignMode::kSim3);
  const Trajectory back = transformed(est, a);
  for (std::size_t i = 0; i < est.size(); ++i) {
    EXPECT_NEAR((back[i].p - gt[i].p).norm(), 0.0, 1e-9);
    EXPECT_NEAR(back[i].q.angularDistance(gt[i].q), 0.0, 1e-9);
  }
  EXPECT_TRUE(align(gt, est, AlignMode::kNone).R.isIdentity());
  EXPECT_EQ(parseAlignMode("sim3"), AlignMode::kSim3);
  EXPECT_EQ(parseAlignMode("se3"), AlignMode::kSE3);
  EXPECT_EQ(parseAlignMode("none"), AlignMode::kNone);
  EXPECT_THROW(parseAlignMode("SE3x"), std::invalid_argument);
  EXPECT_STREQ(toString(AlignMode::kSim3), "sim3");
  EXPECT_NEAR(pathLength(line(11, 0.1, 2.0)), 2.0, 1e-12);
}

TEST(Tum, ReadsTheRealComma2k19GroundTruth) {
  LIWO_REQUIRE_SHARED_DATA(path, "comma2k19_rav4/ground_truth_enu.tum");
  const Trajectory t = readTum(path);
  EXPECT_EQ(t.size(), 1200u);
  const double len = pathLength(t);
  EXPECT_GT(len, 950.0);  // the README: about 1.01 km in 60 s
  EXPECT_LT(len, 1070.0);
  EXPECT_NEAR(t.back().t_s - t.front().t_s, 60.0, 0.5);
}

}  // namespace
}  // namespace liwo::eval
