// The joint refinement's costs: a point's pixel through its whole chain from the root, and the
// pose prior from the keyframes' directions.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <memory>
#include <opencv2/core.hpp>
#include <random>

#include "kagami/body.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/pose.hpp"
#include "solve/chain.hpp"
#include "solve/costs.hpp"
#include "solve/photometric.hpp"

using namespace kagami;

namespace {
// The reference: a chain point's camera-space position on any scalar, for automatic
// differentiation (the solver's chain costs differentiate analytically).
template <class T>
Eigen::Matrix<T, 3, 1> chain_camera_point(const Model& model, const Camera& camera,
                                          const ChainFrame& cf, const Eigen::Vector3d& point,
                                          T const* const* params) {
  Eigen::Matrix<T, 3, 3> R = Eigen::Matrix<T, 3, 3>::Identity();
  Eigen::Matrix<T, 3, 1> p = Eigen::Matrix<T, 3, 1>::Zero();
  T x[4];
  for (size_t j = 0; j < cf.chain.size(); ++j) {
    const Link& link = model.links[cf.chain[j]];
    Eigen::Matrix<T, 3, 3> local;
    if (cf.rot[j][0] < 0) {
      const Eigen::Vector4d& q = cf.fixed_q[j];
      local = rotation_of(Eigen::Quaternion<T>(T(q(0)), T(q(1)), T(q(2)), T(q(3))));
    } else {
      hermite_segment(cf.seg.t0, cf.seg.t1, params[cf.rot[j][0]], params[cf.rot[j][1]],
                      params[cf.rot[j][2]], params[cf.rot[j][3]], 4, cf.seg.frame, x);
      local = track_rotation(link, x);
    }
    if (j == 0) {
      T r[3];
      hermite_segment(cf.seg.t0, cf.seg.t1, params[cf.pos[0]], params[cf.pos[1]], params[cf.pos[2]],
                      params[cf.pos[3]], 3, cf.seg.frame, r);
      p = Eigen::Matrix<T, 3, 1>(r[0], r[1], r[2]);
      R = local;
    } else {
      p = p + R * link.offset.cast<T>();
      R = R * local;
    }
  }
  const Eigen::Matrix<T, 3, 1> world = p + R * point.cast<T>();
  const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d tc = camera.world_to_camera.topRightCorner<3, 1>();
  return detail::times(Rc, world) + tc.cast<T>();
}

// A point track: the point's pixel against the flow's target (full-resolution pixels via scale).
struct ChainTrackCost {
  const Model* model;
  const Camera* camera;
  ChainFrame frame;
  Eigen::Vector3d point;
  double target_u, target_v, scale;

  template <class T>
  bool operator()(T const* const* params, T* residual) const {
    T u, v;
    if (!detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame, point, params), &u,
                          &v))
      return false;
    residual[0] = T(scale) * (u - T(target_u));
    residual[1] = T(scale) * (v - T(target_v));
    return true;
  }
};

// Frame-to-frame optical flow: the point's pixel motion from frame a to b against the flow's.
struct ChainFlowCost {
  const Model* model;
  const Camera* camera;
  ChainFrame frame_a, frame_b;
  Eigen::Vector3d point;
  double flow_u, flow_v, scale;

  template <class T>
  bool operator()(T const* const* params, T* residual) const {
    T ua, va, ub, vb;
    if (!detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame_a, point, params), &ua,
                          &va) ||
        !detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame_b, point, params), &ub,
                          &vb))
      return false;
    residual[0] = T(scale) * (ub - ua - T(flow_u));
    residual[1] = T(scale) * (vb - va - T(flow_v));
    return true;
  }
};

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
      blocks.push_back(qv), blocks.push_back(zero4), blocks.push_back(qv), blocks.push_back(zero4);
      cf.rot.push_back({b, b + 1, b + 2, b + 3});
      cf.fixed_q.emplace_back(Eigen::Vector4d::Zero());
    }
    std::vector<const double*> params;
    for (const auto& b : blocks) params.push_back(b.data());
    const Eigen::Vector3d point(0.01, -0.02, 0.05);
    const Eigen::Vector3d got = chain_camera_point(m, cam, cf, point, params.data());
    const Eigen::Vector3d want =
        cam.to_camera(Eigen::Vector3d(kin.joint[d] + kin.rotation[d] * point));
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

TEST(Chain, AnalyticJacobiansMatchAutomaticDifferentiationAndDifferences) {
  // A hinge knee, a moving segment (tangents non-zero) and a point on the foot: the analytic
  // track and flow costs against the autodiff functors on the same parameters.
  Model m = default_body(1.75, 70);
  m.links[m.find("shin_l")].joint = JointType::Hinge;
  m.links[m.find("shin_l")].axis = Eigen::Vector3d::UnitX();
  finalize_model(m);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  Camera cam;
  cam.width = 640, cam.height = 480, cam.fx = cam.fy = 700, cam.cx = 320, cam.cy = 240;
  cam.world_to_camera.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  cam.world_to_camera.topRightCorner<3, 1>() = Eigen::Vector3d(0, 1.0, 3.0);
  const int d = m.find("foot_l");
  std::vector<int> chain;
  for (int a = d; a >= 0; a = m.links[a].parent) chain.insert(chain.begin(), a);
  // Blocks: root position x0, dx0, x1, dx1, then per link p0, m0, p1, m1.
  std::vector<std::vector<double>> blocks = {
      {0.1, 0.0, 0.95}, {u(rng), u(rng), u(rng)}, {0.2, 0.1, 0.9}, {u(rng), u(rng), u(rng)}};
  std::vector<int> sizes = {3, 3, 3, 3};
  ChainFrame a, b;
  a.chain = b.chain = chain;
  a.seg = SegmentAt{0, 10, 3};
  b.seg = SegmentAt{0, 10, 4};
  a.pos = b.pos = {0, 1, 2, 3};
  for (size_t j = 0; j < chain.size(); ++j) {
    const int i = static_cast<int>(blocks.size());
    for (int k = 0; k < 4; ++k) {
      const Eigen::Quaterniond q = random_rotation(rng, 0.7);
      blocks.push_back(k % 2 ? std::vector<double>{u(rng), u(rng), u(rng), u(rng)}
                             : std::vector<double>{q.w(), q.x(), q.y(), q.z()});
      sizes.push_back(4);
    }
    a.rot.push_back({i, i + 1, i + 2, i + 3});
    a.fixed_q.emplace_back(Eigen::Vector4d::Zero());
  }
  b.rot = a.rot;
  b.fixed_q = a.fixed_q;
  std::vector<const double*> params;
  for (const auto& blk : blocks) params.push_back(blk.data());
  const Eigen::Vector3d point(0.02, 0.03, -0.05);

  auto compare = [&](ceres::CostFunction& analytic, ceres::CostFunction& reference) {
    std::vector<std::vector<double>> ja(blocks.size()), jr(blocks.size());
    std::vector<double*> pa, pr;
    for (size_t i = 0; i < blocks.size(); ++i) {
      ja[i].assign(2 * sizes[i], 0), jr[i].assign(2 * sizes[i], 0);
      pa.push_back(ja[i].data()), pr.push_back(jr[i].data());
    }
    double ra[2], rr[2];
    ASSERT_TRUE(analytic.Evaluate(params.data(), ra, pa.data()));
    ASSERT_TRUE(reference.Evaluate(params.data(), rr, pr.data()));
    EXPECT_NEAR(ra[0], rr[0], 1e-9);
    EXPECT_NEAR(ra[1], rr[1], 1e-9);
    double worst = 0, largest = 0;
    for (size_t i = 0; i < blocks.size(); ++i)
      for (size_t k = 0; k < ja[i].size(); ++k) {
        worst = std::max(worst, std::abs(ja[i][k] - jr[i][k]));
        largest = std::max(largest, std::abs(jr[i][k]));
      }
    EXPECT_GT(largest, 1.0);
    EXPECT_LT(worst, 1e-9 * largest);
  };
  auto with_blocks = [&](auto* cost) {
    for (int size : sizes) cost->AddParameterBlock(size);
    cost->SetNumResiduals(2);
    return cost;
  };
  // With a huge Cauchy scale and weight 1 the robust loss is the identity (to 1e-13): the
  // grouped pixel cost's one point is then the plain residual, checked against autodiff.
  const std::vector<ChainPixelItem> one = {{point, Eigen::Vector2d(300, 200), 1.0}};
  ChainPixelGroupCost track(&m, &cam, a, nullptr, one, 2.0, 1e9, sizes);
  std::unique_ptr<ceres::DynamicAutoDiffCostFunction<ChainTrackCost, 8>> track_ref(
      with_blocks(new ceres::DynamicAutoDiffCostFunction<ChainTrackCost, 8>(
          new ChainTrackCost{&m, &cam, a, point, 300, 200, 2.0})));
  compare(track, *track_ref);
  const std::vector<ChainPixelItem> one_flow = {{point, Eigen::Vector2d(1.5, -0.5), 1.0}};
  ChainPixelGroupCost flow(&m, &cam, a, &b, one_flow, 2.0, 1e9, sizes);
  std::unique_ptr<ceres::DynamicAutoDiffCostFunction<ChainFlowCost, 8>> flow_ref(
      with_blocks(new ceres::DynamicAutoDiffCostFunction<ChainFlowCost, 8>(
          new ChainFlowCost{&m, &cam, a, b, point, 1.5, -0.5, 2.0})));
  compare(flow, *flow_ref);

  // The still and height costs against central differences.
  auto numeric = [&](ceres::CostFunction& cost, int residuals) {
    std::vector<std::vector<double>> jac(blocks.size());
    std::vector<double*> pj;
    for (size_t i = 0; i < blocks.size(); ++i) {
      jac[i].assign(residuals * sizes[i], 0);
      pj.push_back(jac[i].data());
    }
    std::vector<double> r0(residuals), rp(residuals), rm(residuals);
    ASSERT_TRUE(cost.Evaluate(params.data(), r0.data(), pj.data()));
    double worst = 0, largest = 0;
    for (size_t i = 0; i < blocks.size(); ++i) {
      for (int k = 0; k < sizes[i]; ++k) {
        const double keep = blocks[i][k], h = 1e-6;
        blocks[i][k] = keep + h;
        cost.Evaluate(params.data(), rp.data(), nullptr);
        blocks[i][k] = keep - h;
        cost.Evaluate(params.data(), rm.data(), nullptr);
        blocks[i][k] = keep;
        for (int r = 0; r < residuals; ++r) {
          const double fd = (rp[r] - rm[r]) / (2 * h);
          worst = std::max(worst, std::abs(fd - jac[i][r * sizes[i] + k]));
          largest = std::max(largest, std::abs(fd));
        }
      }
    }
    EXPECT_GT(largest, 0.1);
    EXPECT_LT(worst, 1e-6 * largest);
  };
  ChainStillCost still(&m, &cam, a, b, point, 3.0, sizes);
  numeric(still, 3);
  // Several points under a Cauchy loss that bites (residuals of tens of pixels against a scale of
  // 3): the robustified residuals' Jacobian against central differences, and their cost against
  // Ceres' own ScaledLoss(CauchyLoss) on the plain residuals, point by point.
  const std::vector<ChainPixelItem> group = {
      {point, Eigen::Vector2d(300, 200), 0.7},
      {Eigen::Vector3d(-0.03, 0.01, -0.02), Eigen::Vector2d(330, 180), 0.2},
      {Eigen::Vector3d(0.0, -0.04, -0.06), Eigen::Vector2d(310, 260), 1.3}};
  ChainPixelGroupCost tracks(&m, &cam, a, nullptr, group, 2.0, 3.0, sizes);
  numeric(tracks, 6);
  ChainPixelGroupCost flows(&m, &cam, a, &b, group, 2.0, 3.0, sizes);
  numeric(flows, 6);
  std::vector<double> robust(6);
  ASSERT_TRUE(tracks.Evaluate(params.data(), robust.data(), nullptr));
  for (size_t n = 0; n < group.size(); ++n) {
    std::unique_ptr<ceres::DynamicAutoDiffCostFunction<ChainTrackCost, 8>> plain(
        with_blocks(new ceres::DynamicAutoDiffCostFunction<ChainTrackCost, 8>(new ChainTrackCost{
            &m, &cam, a, group[n].point, group[n].target.x(), group[n].target.y(), 2.0})));
    double r[2];
    ASSERT_TRUE(plain->Evaluate(params.data(), r, nullptr));
    const ceres::ScaledLoss loss(new ceres::CauchyLoss(3.0), group[n].weight,
                                 ceres::TAKE_OWNERSHIP);
    double rho[3];
    loss.Evaluate(r[0] * r[0] + r[1] * r[1], rho);
    EXPECT_GT(r[0] * r[0] + r[1] * r[1], 9.0);  // past the Cauchy scale
    EXPECT_NEAR(robust[2 * n] * robust[2 * n] + robust[2 * n + 1] * robust[2 * n + 1], rho[0],
                1e-9 * rho[0]);
  }
  ChainHeightCost height(&m, &cam, a, point, 0.05, 2.0, sizes);
  numeric(height, 1);
  // The anchor cost samples a smooth image at the point's pixel.
  cv::Mat picture(480, 640, CV_32F);
  for (int y = 0; y < picture.rows; ++y)
    for (int x = 0; x < picture.cols; ++x)
      picture.at<float>(y, x) = 0.5f + 0.4f * std::sin(0.05f * x) * std::cos(0.04f * y);
  const ImageSampler sampler(picture);
  ChainAnchorCost anchor(&m, &cam, a, point, &sampler, 0.3, sizes);
  numeric(anchor, 1);
  double intensity;
  ASSERT_TRUE(anchor.Evaluate(params.data(), &intensity, nullptr));
  double pu, pv;
  ASSERT_TRUE(detail::pixel_of(cam, chain_camera_point(m, cam, a, point, params.data()), &pu, &pv));
  ASSERT_TRUE(pu > 2 && pv > 2 && pu < 637 && pv < 477) << pu << " " << pv;
  EXPECT_NEAR(intensity, sampler.sample(pu, pv) - 0.3, 1e-12);
  // The height is the world z of the point.
  double z;
  ASSERT_TRUE(height.Evaluate(params.data(), &z, nullptr));
  const Eigen::Vector3d c = chain_camera_point(m, cam, a, point, params.data());
  const Eigen::Matrix3d Rc = cam.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d world =
      Rc.transpose() * (c - Eigen::Vector3d(cam.world_to_camera.topRightCorner<3, 1>()));
  EXPECT_NEAR(z, 2.0 * (world.z() - 0.05), 1e-12);
}
