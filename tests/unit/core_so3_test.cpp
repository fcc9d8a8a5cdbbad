#include "liwo/core/manifold.hpp"
#include "liwo/core/so3.hpp"

#include <gtest/gtest.h>

namespace liwo {
namespace {

TEST(So3, ExpLogRoundTrip) {
  for (const Eigen::Vector3d& w : {Eigen::Vector3d(0.1, -0.2, 0.3), Eigen::Vector3d(1e-9, 0, 2e-9),
                                  Eigen::Vector3d(2.5, 0.3, -1.0)}) {
    EXPECT_TRUE(so3::logQ(so3::expQ(w)).isApprox(w, 1e-9)) << w.transpose();
    EXPECT_TRUE(so3::log(so3::exp(w)).isApprox(w, 1e-9)) << w.transpose();
  }
}

TEST(So3, RightJacobianMatchesNumeric) {
  const Eigen::Vector3d w(0.4, -0.7, 0.2);
  const Eigen::Matrix3d Jr = so3::rightJacobian(w);
  const double h = 1e-6;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[i] = h;
    // Exp(w)^-1 Exp(w + d) = Exp(Jr d)
    const Eigen::Vector3d col = so3::log(so3::exp(w).transpose() * so3::exp(w + d)) / h;
    EXPECT_TRUE(col.isApprox(Jr.col(i), 1e-5)) << i;
  }
  EXPECT_TRUE((so3::rightJacobianInverse(w) * Jr).isApprox(Eigen::Matrix3d::Identity(), 1e-9));
}

TEST(RightQuaternionManifold, PlusIsRightMultiplicationAndMinusInverts) {
  const RightQuaternionManifold m;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.8, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Vector3d d(0.01, -0.02, 0.03);
  Eigen::Quaterniond out;
  ASSERT_TRUE(m.Plus(q.coeffs().data(), d.data(), out.coeffs().data()));
  EXPECT_TRUE(out.isApprox(q * so3::expQ(d), 1e-12));
  Eigen::Vector3d back;
  ASSERT_TRUE(m.Minus(out.coeffs().data(), q.coeffs().data(), back.data()));
  EXPECT_TRUE(back.isApprox(d, 1e-10));
}

}  // namespace
}  // namespace liwo

namespace liwo {
namespace {
TEST(StateBlocks, RoundTripsNavState) {
  NavState x;
  x.t_ns = 42;
  x.p = {1, 2, 3};
  x.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  x.v = {4, 5, 6};
  x.ba = {0.1, 0.2, 0.3};
  x.bg = {0.01, 0.02, 0.03};
  const NavState y = StateBlocks::fromState(x).toState();
  EXPECT_EQ(y.t_ns, 42);
  EXPECT_TRUE(y.p.isApprox(x.p));
  EXPECT_TRUE(y.q.isApprox(x.q));
  EXPECT_TRUE(y.v.isApprox(x.v));
  EXPECT_TRUE(y.ba.isApprox(x.ba));
  EXPECT_TRUE(y.bg.isApprox(x.bg));
}
}  // namespace
}  // namespace liwo
