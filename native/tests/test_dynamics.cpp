// Newton-Euler inverse dynamics: hand-computed static torques, physical identities (free fall,
// symmetric positive mass matrix), no heap allocation per call, Jet derivatives, and the
// finite-difference state of eqs. 11-12 on the rotation group.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <atomic>
#include <cstdlib>
#include <random>

#include "kagami/body.hpp"
#include "kagami/dynamics.hpp"
#include "kagami/pose.hpp"

using namespace kagami;
using nlohmann::json;

// Every allocation in the process goes through malloc (operator new and Eigen both call it), so
// counting malloc calls while a flag is up detects any heap allocation by rnea. AddressSanitizer
// owns malloc: the sanitized build (KAGAMI_SANITIZE) does not count.
#if defined(__SANITIZE_ADDRESS__)
#define KAGAMI_TEST_COUNTS_ALLOCATIONS 0
#else
#define KAGAMI_TEST_COUNTS_ALLOCATIONS 1
#endif
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace
#if KAGAMI_TEST_COUNTS_ALLOCATIONS
extern "C" void* __libc_malloc(size_t);
extern "C" void* malloc(size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_malloc(size);
}
#endif

namespace {

// A fixed base block with one horizontal arm on a hinge about y.
Model arm_body(const char* dof) {
  json b = json::parse(R"({"links": [
    {"name": "base", "parent": null, "tip": [0, 0, 0.2], "radius": 0.1, "mass": 5},
    {"name": "arm", "parent": "base", "offset": [0, 0, 0.2], "tip": [1, 0, 0], "radius": 0.05, "mass": 2}
  ]})");
  b["links"][1]["dof"] = dof;
  if (std::string(dof) == "hinge") b["links"][1]["axis"] = {0, 1, 0};
  return body_from_json(b);
}

Eigen::VectorXd rest_q(const Model& m) {
  Eigen::VectorXd q;
  pose_to_q(m, identity_pose(m), q);
  return q;
}

// A random state drawn from rng: random unit quaternions on the root and the ball joints,
// hinge_angle on every hinge, then normal components of v and a.
void random_state(const Model& m, std::mt19937& rng, double hinge_angle, Eigen::VectorXd& q,
                  Eigen::VectorXd& v, Eigen::VectorXd& a) {
  std::normal_distribution<double> n(0, 1);
  q = rest_q(m);
  v.resize(m.nv);
  a.resize(m.nv);
  for (const Link& l : m.links) {
    if (l.joint == JointType::Ball || l.joint == JointType::Free)
      q.segment<4>(l.idx_q + (l.parent < 0 ? 3 : 0)) =
          Eigen::Vector4d(n(rng), n(rng), n(rng), n(rng)).normalized();
    if (l.joint == JointType::Hinge) q(l.idx_q) = hinge_angle;
  }
  for (int k = 0; k < m.nv; ++k) v(k) = n(rng), a(k) = n(rng);
}

}  // namespace

TEST(Dynamics, StaticGravityTorqueOfAHorizontalArm) {
  const Model m = arm_body("hinge");
  DynamicsData data(m);
  Eigen::VectorXd q = rest_q(m), v = Eigen::VectorXd::Zero(m.nv), a = Eigen::VectorXd::Zero(m.nv);
  rnea(m, data, q, v, a);
  // Holding 2 kg with its com 0.5 m out along +x against g = 9.81 down: the joint supplies
  // -(r x F_g) = -((0.5, 0, 0) x (0, 0, -19.62)) = (0, -9.81, 0); about +y that is -9.81 N m.
  EXPECT_NEAR(data.tau(6), -9.81, 1e-12);
  // The base carries the whole weight (7 kg) upwards; moment about its joint from the arm.
  EXPECT_NEAR(data.tau(0), 0, 1e-12);
  EXPECT_NEAR(data.tau(2), 7 * 9.81, 1e-12);
  EXPECT_NEAR(data.tau(4), -9.81, 1e-12);
  // Raised by 30 degrees (rotation about +y by -30 deg lifts the +x arm): torque scales by cos.
  q(7) = -M_PI / 6;
  rnea(m, data, q, v, a);
  EXPECT_NEAR(data.tau(6), -9.81 * std::cos(M_PI / 6), 1e-12);
  // A ball joint gives the same moment vector.
  const Model ball = arm_body("ball");
  DynamicsData bd(ball);
  rnea(ball, bd, rest_q(ball), Eigen::VectorXd::Zero(ball.nv), Eigen::VectorXd::Zero(ball.nv));
  EXPECT_NEAR(bd.tau(6), 0, 1e-12);
  EXPECT_NEAR(bd.tau(7), -9.81, 1e-12);
  EXPECT_NEAR(bd.tau(8), 0, 1e-12);
}

TEST(Dynamics, SpinningArmNeedsCentripetalForceOnly) {
  // The arm spins about the vertical at rate w with no gravity: the base must pull the arm's
  // com inwards with m w^2 r, and no hinge torque is needed.
  Model m = arm_body("ball");
  m.gravity.setZero();
  DynamicsData data(m);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(m.nv), a = Eigen::VectorXd::Zero(m.nv);
  const double w = 3.0;
  v(8) = w;  // ball rate about z (child frame)
  rnea(m, data, rest_q(m), v, a);
  EXPECT_NEAR(data.tau(0), -2 * w * w * 0.5, 1e-12);  // force on the base, towards -x...
  EXPECT_NEAR(data.tau(8), 0, 1e-12);
}

TEST(Dynamics, FreeFallNeedsNoForce) {
  const Model m = default_body(1.75, 70);
  DynamicsData data(m);
  std::mt19937 rng(4);
  std::normal_distribution<double> n(0, 1);
  Eigen::VectorXd q = rest_q(m);
  for (const Link& l : m.links)
    if (l.joint == JointType::Ball)
      q.segment<4>(l.idx_q) = Eigen::Vector4d(n(rng), n(rng), n(rng), n(rng)).normalized();
  Eigen::VectorXd v = Eigen::VectorXd::Zero(m.nv), a = Eigen::VectorXd::Zero(m.nv);
  a.head<3>() = m.gravity;
  rnea(m, data, q, v, a);
  EXPECT_LT(data.tau.cwiseAbs().maxCoeff(), 1e-11);
}

TEST(Dynamics, MassMatrixIsSymmetricPositiveDefinite) {
  const Model m = default_body(1.75, 70);
  DynamicsData data(m);
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  Eigen::VectorXd q = rest_q(m);
  for (const Link& l : m.links)
    if (l.joint != JointType::Fixed)
      q.segment<4>(l.idx_q + (l.parent < 0 ? 3 : 0)) =
          Eigen::Vector4d(n(rng), n(rng), n(rng), n(rng)).normalized();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(m.nv);
  rnea(m, data, q, zero, zero);
  const Eigen::VectorXd gravity = data.tau;
  Eigen::MatrixXd M(m.nv, m.nv);
  for (int k = 0; k < m.nv; ++k) {
    rnea(m, data, q, zero, Eigen::VectorXd::Unit(m.nv, k));
    M.col(k) = data.tau - gravity;
  }
  EXPECT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(M).eigenvalues().minCoeff(), 0);
  // The linear block is the total mass.
  EXPECT_NEAR(M(0, 0), 70, 1e-9);
  EXPECT_NEAR(M(2, 2), 70, 1e-9);
}

TEST(Dynamics, NoHeapAllocationPerCall) {
  if (!KAGAMI_TEST_COUNTS_ALLOCATIONS) GTEST_SKIP() << "malloc is AddressSanitizer's here";
  const Model m = default_body(1.75, 70);
  DynamicsData data(m);
  DynamicsDataT<ceres::Jet<double, 16>> jet_data(m);
  const Eigen::VectorXd q = rest_q(m), v = Eigen::VectorXd::Ones(m.nv),
                        a = Eigen::VectorXd::Ones(m.nv);
  const VectorX<ceres::Jet<double, 16>> qj = q.cast<ceres::Jet<double, 16>>(),
                                        vj = v.cast<ceres::Jet<double, 16>>(),
                                        aj = a.cast<ceres::Jet<double, 16>>();
  // The counter works: a vector allocation is seen.
  g_allocations = 0;
  g_counting = true;
  {
    std::vector<double> probe(100);
    (void)probe;
  }
  g_counting = false;
  EXPECT_GE(g_allocations.load(), 1);
  g_allocations = 0;
  g_counting = true;
  for (int i = 0; i < 10; ++i) {
    rnea(m, data, q, v, a);
    rnea(m, jet_data, qj, vj, aj);
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
}

TEST(Dynamics, WrongSizesThrow) {
  const Model m = default_body(1.75, 70);
  DynamicsData data(m);
  const Eigen::VectorXd q = rest_q(m), v = Eigen::VectorXd::Zero(m.nv);
  EXPECT_THROW(rnea(m, data, q, v, Eigen::VectorXd(3)), std::invalid_argument);
  const Model other = arm_body("hinge");
  EXPECT_THROW(rnea(other, data, rest_q(other), Eigen::VectorXd::Zero(other.nv),
                    Eigen::VectorXd::Zero(other.nv)),
               std::invalid_argument);
}

TEST(Dynamics, JetDerivativesMatchFiniteDifferences) {
  constexpr int N = 12;
  using J = ceres::Jet<double, N>;
  json b = body_to_json(default_body(1.75, 70));
  b["links"][12]["dof"] = "hinge";  // shin_l
  b["links"][12]["axis"] = {1, 0, 0};
  const Model m = body_from_json(b);
  std::mt19937 rng(6);
  Eigen::VectorXd q, v, a;
  random_state(m, rng, 0.7, q, v, a);
  // Seeds: 4 coordinates of q (root quaternion x, a ball w, the hinge angle, a ball z),
  // 4 of v and 4 of a.
  const int hinge_q = m.links[12].idx_q;
  const int qs[4] = {4, m.links[6].idx_q, hinge_q, m.links[3].idx_q + 3};
  const int vs[4] = {1, 5, m.links[12].idx_v, 30}, as[4] = {0, 3, m.links[12].idx_v, 40};
  VectorX<J> qj = q.cast<J>(), vj = v.cast<J>(), aj = a.cast<J>();
  for (int k = 0; k < 4; ++k) {
    qj(qs[k]).v[k] = 1;
    vj(vs[k]).v[4 + k] = 1;
    aj(as[k]).v[8 + k] = 1;
  }
  DynamicsDataT<J> jd(m);
  rnea(m, jd, qj, vj, aj);
  DynamicsData dp(m), dm(m);
  for (int s = 0; s < N; ++s) {
    Eigen::VectorXd qp = q, qm = q, vp = v, vm = v, ap = a, am = a;
    const double h = 1e-6;
    Eigen::VectorXd* xp = s < 4 ? &qp : s < 8 ? &vp : &ap;
    Eigen::VectorXd* xm = s < 4 ? &qm : s < 8 ? &vm : &am;
    const int idx = s < 4 ? qs[s] : s < 8 ? vs[s - 4] : as[s - 8];
    (*xp)(idx) += h;
    (*xm)(idx) -= h;
    rnea(m, dp, qp, vp, ap);
    rnea(m, dm, qm, vm, am);
    const Eigen::VectorXd fd = (dp.tau - dm.tau) / (2 * h);
    double worst = 0;
    for (int k = 0; k < m.nv; ++k)
      worst = std::max(worst, std::abs(jd.tau(k).v[s] - fd(k)) / std::max(1.0, std::abs(fd(k))));
    EXPECT_LT(worst, 1e-6) << "seed " << s;
  }
  for (int k = 0; k < m.nv; ++k)
    EXPECT_DOUBLE_EQ(jd.tau(k).a, [&] {
      DynamicsData d(m);
      rnea(m, d, q, v, a);
      return d.tau(k);
    }());
}

// ---- finite_difference_state ----

TEST(FiniteDifference, ConstantRatesAreRecoveredExactly) {
  json b = body_to_json(default_body(1.75, 70));
  b["links"][12]["dof"] = "hinge";
  b["links"][12]["axis"] = {1, 0, 0};
  const Model m = body_from_json(b);
  const double H = 1.0 / 30;
  const Eigen::Vector3d w_root(0.3, -1.2, 2.0), w_ball(-2.0, 0.5, 1.5);
  const Eigen::Vector3d p0(0.1, 0.2, 0.9), vel(0.5, -0.1, 0.2), acc(1.0, 2.0, -3.0);
  const double rate = 1.7;
  auto pose_at = [&](double t) {
    Pose p = identity_pose(m);
    p.root_position = p0 + vel * t + 0.5 * acc * t * t;
    // Constant body-frame rates: R(t) = R0 exp(t w).
    const Eigen::Quaterniond r0(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 1, 0).normalized()));
    p.rotations[0] =
        r0 * Eigen::Quaterniond(Eigen::AngleAxisd(t * w_root.norm(), w_root.normalized()));
    p.rotations[5] = Eigen::Quaterniond(Eigen::AngleAxisd(t * w_ball.norm(), w_ball.normalized()));
    p.rotations[12] =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.3 + rate * t, Eigen::Vector3d::UnitX()));
    return p;
  };
  Eigen::VectorXd q, v, a;
  finite_difference_state(m, pose_at(-H), pose_at(0), pose_at(H), H, q, v, a);
  ASSERT_EQ(q.size(), m.nq);
  ASSERT_EQ(v.size(), m.nv);
  Eigen::VectorXd q0;
  pose_to_q(m, pose_at(0), q0);
  EXPECT_NEAR((q - q0).norm(), 0, 1e-15);
  EXPECT_NEAR((v.head<3>() - vel).norm(), 0, 1e-12);
  EXPECT_NEAR((a.head<3>() - acc).norm(), 0, 1e-9);
  EXPECT_NEAR((v.segment<3>(3) - w_root).norm(), 0, 1e-12);  // root frame
  EXPECT_NEAR(a.segment<3>(3).norm(), 0, 1e-9);
  EXPECT_NEAR((v.segment<3>(m.links[5].idx_v) - w_ball).norm(), 0, 1e-12);
  EXPECT_NEAR(v(m.links[12].idx_v), rate, 1e-12);
  EXPECT_NEAR(a(m.links[12].idx_v), 0, 1e-9);
  EXPECT_NEAR(v.tail(3).norm(), 0, 1e-15);  // foot_r at rest
}

TEST(FiniteDifference, AngularAccelerationOfAGrowingRate) {
  // Rotation about a fixed axis with angle 0.5 alpha t^2: rate alpha t, acceleration alpha.
  const Model m = default_body(1.75, 70);
  const double H = 0.01, alpha = 4.0;
  const Eigen::Vector3d u = Eigen::Vector3d(0.2, -0.5, 1).normalized();
  auto pose_at = [&](double t) {
    Pose p = identity_pose(m);
    p.rotations[7] = Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * alpha * (t + 1) * (t + 1), u));
    return p;
  };
  Eigen::VectorXd q, v, a;
  finite_difference_state(m, pose_at(-H), pose_at(0), pose_at(H), H, q, v, a);
  EXPECT_NEAR((v.segment<3>(m.links[7].idx_v) - alpha * u).norm(), 0, 1e-10);
  EXPECT_NEAR((a.segment<3>(m.links[7].idx_v) - alpha * u).norm(), 0, 1e-9);
}

TEST(FiniteDifference, JetSafeAtZeroAngle) {
  // Identity rotations everywhere (the common case at the start of a solve): the log map's
  // derivative there is finite and matches finite differences.
  using J = ceres::Jet<double, 3>;
  const Model m = default_body(1.75, 70);
  const Pose rest = identity_pose(m);
  auto to_jet = [&](const Pose& p) {
    PoseT<J> pj;
    pj.root_position = p.root_position.cast<J>();
    for (const auto& r : p.rotations) pj.rotations.push_back(r.cast<J>());
    return pj;
  };
  PoseT<J> prev = to_jet(rest), cur = to_jet(rest), next = to_jet(rest);
  const int ball = 5;
  for (int k = 0; k < 3; ++k) next.rotations[ball].coeffs()(k).v[k] = 1;  // d/d(x, y, z) of next
  const double H = 0.1;
  VectorX<J> q, v, a;
  finite_difference_state(m, prev, cur, next, H, q, v, a);
  const int iv = m.links[ball].idx_v;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(std::isfinite(v(iv + c).v[k]));
      // d log / d(x,y,z) at the identity is 2 I: v = (2 dx) / 2H, a = 2 dx / H^2.
      EXPECT_NEAR(v(iv + c).v[k], c == k ? 2 / (2 * H) : 0, 1e-12);
      EXPECT_NEAR(a(iv + c).v[k], c == k ? 2 / (H * H) : 0, 1e-9);
    }
  EXPECT_EQ(v(iv).a, 0.0);
}

TEST(FiniteDifference, LogMapIsSmoothAcrossTheSeriesThreshold) {
  for (double angle : {1e-9, 1e-7, 1e-6, 1e-3, 0.5, 3.0}) {
    const Eigen::Vector3d u = Eigen::Vector3d(1, -2, 0.5).normalized();
    const Eigen::Quaterniond r(Eigen::AngleAxisd(angle, u));
    const Eigen::Vector3d l = quaternion_log(r.w(), r.x(), r.y(), r.z());
    EXPECT_NEAR((l - angle * u).norm(), 0, 1e-15 + 1e-14 * angle) << angle;
    const Eigen::Vector3d s =
        quaternion_log(3 * r.w(), 3 * r.x(), 3 * r.y(), 3 * r.z());  // scale-free
    EXPECT_NEAR((s - angle * u).norm(), 0, 1e-15 + 1e-14 * angle) << angle;
    const Eigen::Vector3d f = quaternion_log(-r.w(), -r.x(), -r.y(), -r.z());  // other hemisphere
    EXPECT_NEAR((f - angle * u).norm(), 0, 1e-15 + 1e-14 * angle) << angle;
  }
}

TEST(Dynamics, SingleLinkTorqueEqualsFullRnea) {
  json b = body_to_json(default_body(1.75, 70));
  b["links"][12]["dof"] = "hinge";
  b["links"][12]["axis"] = {1, 0, 0};
  b["links"][7]["dof"] = "fixed";
  const Model m = body_from_json(b);
  std::mt19937 rng(8);
  Eigen::VectorXd q, v, a;
  random_state(m, rng, 0.4, q, v, a);
  DynamicsData full(m), one(m);
  rnea(m, full, q, v, a);
  for (int i = 0; i < m.size(); ++i) {
    one.tau.setConstant(1e300);
    rnea_link(m, one, q, v, a, i);
    const Link& l = m.links[i];
    const int nv = l.joint == JointType::Free    ? 6
                   : l.joint == JointType::Ball  ? 3
                   : l.joint == JointType::Hinge ? 1
                                                 : 0;
    for (int k = 0; k < nv; ++k)
      EXPECT_NEAR(one.tau(l.idx_v + k), full.tau(l.idx_v + k), 1e-12) << l.name;
  }
  // Only the subtree is touched: the hand's torque leaves the root's entries stale.
  one.tau.setConstant(1e300);
  rnea_link(m, one, q, v, a, m.find("hand_r"));
  EXPECT_EQ(one.tau(0), 1e300);
  EXPECT_THROW(rnea_link(m, one, q, v, a, 17), std::invalid_argument);
  if (KAGAMI_TEST_COUNTS_ALLOCATIONS) {
    g_allocations = 0;
    g_counting = true;
    rnea_link(m, one, q, v, a, 3);
    g_counting = false;
    EXPECT_EQ(g_allocations.load(), 0);
  }
}

TEST(FiniteDifference, ExpInvertsLogAndIsJetSafeAtZero) {
  for (double angle : {0.0, 1e-8, 1e-4, 0.7, 3.0}) {
    const Eigen::Vector3d r = angle * Eigen::Vector3d(0.3, -1, 0.4).normalized();
    const Eigen::Quaterniond q = quaternion_exp(r);
    EXPECT_NEAR(q.norm(), 1, 1e-15);
    EXPECT_NEAR((quaternion_log(q.w(), q.x(), q.y(), q.z()) - r).norm(), 0, 1e-14) << angle;
    if (angle > 0)
      EXPECT_NEAR(q.angularDistance(Eigen::Quaterniond(Eigen::AngleAxisd(angle, r / angle))), 0,
                  1e-7);
  }
  using J = ceres::Jet<double, 3>;
  const Eigen::Matrix<J, 3, 1> zero(J(0, 0), J(0, 1), J(0, 2));
  const Eigen::Quaternion<J> q = quaternion_exp(zero);
  EXPECT_EQ(q.w().a, 1.0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(q.w().v[k], 0.0);
    EXPECT_NEAR(q.vec()(k).v[k], 0.5, 1e-15);  // d exp / d r at 0 = (0, I / 2)
  }
}

TEST(Dynamics, QuaternionsNeedNotBeUnit) {
  const Model m = default_body(1.75, 70);
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0, 1);
  Eigen::VectorXd q = rest_q(m), v(m.nv), a(m.nv);
  for (const Link& l : m.links)
    q.segment<4>(l.idx_q + (l.parent < 0 ? 3 : 0)) =
        Eigen::Vector4d(n(rng), n(rng), n(rng), n(rng)).normalized();
  for (int k = 0; k < m.nv; ++k) v(k) = n(rng), a(k) = n(rng);
  DynamicsData unit(m), scaled(m);
  rnea(m, unit, q, v, a);
  for (const Link& l : m.links) q.segment<4>(l.idx_q + (l.parent < 0 ? 3 : 0)) *= 1.7;
  rnea(m, scaled, q, v, a);
  EXPECT_LT((unit.tau - scaled.tau).cwiseAbs().maxCoeff(), 1e-11);
}
