// Forward kinematics: the contract's composition rules, on double and on ceres::Jet.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "kagami/body.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/pose.hpp"

using namespace kagami;

TEST(Kinematics, RestPoseGivesRestJointsAndTips) {
  const Model m = default_body(1.75, 70);
  Kinematics k;
  forward_kinematics(m, identity_pose(m), k);
  ASSERT_EQ(k.joint.size(), 17u);
  for (int i = 0; i < m.size(); ++i) {
    const Link& l = m.links[i];
    const Eigen::Vector3d expected =
        l.parent < 0 ? m.rest_root_position : Eigen::Vector3d(k.joint[l.parent] + l.offset);
    EXPECT_NEAR((k.joint[i] - expected).norm(), 0, 1e-15) << l.name;
    EXPECT_NEAR((k.tip[i] - k.joint[i] - l.tip).norm(), 0, 1e-15) << l.name;
    EXPECT_TRUE(k.rotation[i].isIdentity(1e-15));
  }
  // The left hand hangs at +X, below the shoulder.
  const int hand = m.find("hand_l");
  EXPECT_GT(k.joint[hand].x(), 0.2);
  EXPECT_LT(k.tip[hand].z(), k.joint[m.find("upperarm_l")].z() - 0.7);
}

TEST(Kinematics, RotationsComposeDownTheChain) {
  const Model m = default_body(1.75, 70);
  Pose p = identity_pose(m);
  p.root_position = Eigen::Vector3d(0.5, -0.2, 1.0);
  const Eigen::Quaterniond yaw(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  const Eigen::Quaterniond elbow(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()));
  p.rotations[0] = yaw;
  const int forearm = m.find("forearm_l"), hand = m.find("hand_l"), upper = m.find("upperarm_l");
  p.rotations[forearm] = elbow;
  Kinematics k;
  forward_kinematics(m, p, k);
  EXPECT_NEAR((k.joint[0] - p.root_position).norm(), 0, 1e-15);
  // R_world(forearm) = R_root * R_local(forearm) (upper arm and trunk are at rest).
  EXPECT_NEAR((k.rotation[forearm] - (yaw * elbow).toRotationMatrix()).norm(), 0, 1e-15);
  // p(hand) = p(forearm) + R_world(forearm) offset(hand); the forearm now points along the
  // yawed +Y axis: R_z(90) R_x(90) (0, 0, -L) = R_z(90) (0, L, 0) = (-L, 0, 0).
  const double L = m.links[hand].offset.norm();
  EXPECT_NEAR((k.joint[hand] - k.joint[forearm] - Eigen::Vector3d(-L, 0, 0)).norm(), 0, 1e-14);
  // The shoulder moved with the root: p(upperarm) = p(root) + R_root (offset sum).
  const Eigen::Vector3d trunk = m.links[1].offset + m.links[2].offset + m.links[upper].offset;
  EXPECT_NEAR((k.joint[upper] - p.root_position - yaw * trunk).norm(), 0, 1e-14);
  p.rotations.pop_back();
  EXPECT_THROW(forward_kinematics(m, p, k), std::invalid_argument);
}

TEST(Kinematics, JetDerivativesMatchFiniteDifferences) {
  using J = ceres::Jet<double, 4>;
  const Model m = default_body(1.75, 70);
  const int shin = m.find("shin_r"), foot = m.find("foot_r");
  auto pose_at = [&](const double* x) {
    Pose p = identity_pose(m);
    p.rotations[0] = Eigen::Quaterniond(1.0, 0.1, 0.2, x[3]);  // not unit: normalised by FK
    p.rotations[shin] = Eigen::Quaterniond(Eigen::AngleAxisd(x[0], Eigen::Vector3d::UnitX())) *
                        Eigen::Quaterniond(Eigen::AngleAxisd(x[1], Eigen::Vector3d::UnitY()));
    p.root_position.x() = x[2];
    return p;
  };
  const double x0[4] = {0.4, -0.3, 0.1, 0.05};
  PoseT<J> pj;
  const Pose p0 = pose_at(x0);
  pj.root_position = p0.root_position.cast<J>();
  pj.root_position.x() = J(x0[2], 2);
  for (const auto& r : p0.rotations) pj.rotations.push_back(r.cast<J>());
  {  // shin rotation as a Jet function of x[0], x[1]
    const J a(x0[0], 0), b(x0[1], 1);
    using std::cos;
    using std::sin;
    const Eigen::Quaternion<J> qa(cos(a / 2.0), sin(a / 2.0), J(0), J(0));
    const Eigen::Quaternion<J> qb(cos(b / 2.0), J(0), sin(b / 2.0), J(0));
    pj.rotations[shin] = qa * qb;
    pj.rotations[0] = Eigen::Quaternion<J>(J(1.0), J(0.1), J(0.2), J(x0[3], 3));
  }
  KinematicsT<J> kj;
  forward_kinematics(m, pj, kj);
  for (int d = 0; d < 4; ++d) {
    double xp[4], xm[4];
    std::copy(x0, x0 + 4, xp);
    std::copy(x0, x0 + 4, xm);
    const double h = 1e-6;
    xp[d] += h;
    xm[d] -= h;
    Kinematics kp, km;
    forward_kinematics(m, pose_at(xp), kp);
    forward_kinematics(m, pose_at(xm), km);
    const Eigen::Vector3d fd = (kp.tip[foot] - km.tip[foot]) / (2 * h);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(kj.tip[foot](c).v[d], fd(c), 1e-7) << "d " << d << " c " << c;
  }
}
