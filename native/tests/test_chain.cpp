// The joint refinement's costs: a point's pixel through its whole chain from the root, and the
// pose prior from the keyframes' directions.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "kagami/body.hpp"
#include "kagami/chain.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/photometric.hpp"
#include "kagami/pose.hpp"

using namespace kagami;

namespace {
Eigen::Quaterniond random_rotation(std::mt19937& rng, double max_angle) {
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(max_angle * u(rng), axis));
}
}  // namespace

TEST(Chain, CameraPointMatchesForwardKinematicsThroughTheChain) {
  const Model m = default_body(1.75, 70);
  std::mt19937 rng(7);
  Pose pose = identity_pose(m);
  pose.root_position = Eigen::Vector3d(0.3, -0.1, 0.95);
  for (auto& q : pose.rotations) q = random_rotation(rng, 0.8);
  Kinematics kin;
  forward_kinematics(m, pose, kin);
  Camera cam;
  cam.width = 640, cam.height = 480, cam.fx = cam.fy = 700, cam.cx = 320, cam.cy = 240;
  cam.world_to_camera.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  cam.world_to_camera.topRightCorner<3, 1>() = Eigen::Vector3d(0, 1.0, 3.0);

  // Constant segments (value at both ends, zero tangents) evaluate to the pose at any frame.
  for (const char* name : {"foot_l", "hand_r", "head", "pelvis"}) {
    const int d = m.find(name);
    ChainFrame cf;
    for (int a = d; a >= 0; a = m.links[a].parent) cf.chain.insert(cf.chain.begin(), a);
    cf.seg = SegmentAt{0, 10, 4};
    std::vector<std::vector<double>> blocks;
    const std::vector<double> zero4(4, 0.0), zero3(3, 0.0);
    const std::vector<double> x = {pose.root_position.x(), pose.root_position.y(),
                                   pose.root_position.z()};
    blocks = {x, zero3, x, zero3};
    cf.pos = {0, 1, 2, 3};
    for (int a : cf.chain) {
      const Eigen::Quaterniond& q = pose.rotations[a];
      const std::vector<double> qv = {q.w(), q.x(), q.y(), q.z()};
      const int b = static_cast<int>(blocks.size());
      blocks.push_back(qv), blocks.push_back(zero4), blocks.push_back(qv),
          blocks.push_back(zero4);
      cf.rot.push_back({b, b + 1, b + 2, b + 3});
      cf.fixed_q.emplace_back(Eigen::Vector4d::Zero());
    }
    std::vector<const double*> params;
    for (const auto& b : blocks) params.push_back(b.data());
    const Eigen::Vector3d point(0.01, -0.02, 0.05);
    const Eigen::Vector3d got = chain_camera_point(m, cam, cf, point, params.data());
    const Eigen::Vector3d want = cam.to_camera(Eigen::Vector3d(kin.joint[d] + kin.rotation[d] * point));
    EXPECT_LT((got - want).norm(), 1e-12) << name;
  }
}

TEST(Chain, PosePriorLeavesTheKeysMainDirectionFree) {
  // Keys bending about x only: bending further costs nothing, twisting about z does.
  PosePriorCost prior;
  prior.seg = SegmentAt{0, 10, 5};
  prior.axis[0] = Eigen::Vector3d::UnitY();
  prior.axis[1] = Eigen::Vector3d::UnitZ();
  prior.mean[0] = prior.mean[1] = 0;
  prior.weight[0] = prior.weight[1] = 2.0;
  const double zero[4] = {0, 0, 0, 0};
  auto residual = [&](const Eigen::Quaterniond& q) {
    const double v[4] = {q.w(), q.x(), q.y(), q.z()};
    Eigen::Vector2d r;
    prior(v, zero, v, zero, r.data());
    return r;
  };
  const Eigen::Quaterniond bend(Eigen::AngleAxisd(1.4, Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond twist(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  EXPECT_LT(residual(bend).norm(), 1e-12);
  EXPECT_NEAR(residual(twist)(1), 2.0 * std::sin(0.2), 1e-12);
  EXPECT_NEAR(residual(twist)(0), 0.0, 1e-12);
  // The quaternion's scale does not matter (tracks are normalised on evaluation).
  Eigen::Quaterniond scaled = twist;
  scaled.coeffs() *= 3.0;
  EXPECT_NEAR(residual(scaled)(1), 2.0 * std::sin(0.2), 1e-12);
}
