// Landmark targets: bindings to the rig, offsets measured at the keys, swaps and outliers.
#include <gtest/gtest.h>

#include <cmath>

#include "kagami/kinematics.hpp"
#include "kagami/pose.hpp"
#include "solve/landmark_targets.hpp"

namespace kagami {
namespace {

// 640x480, 700 px focal, 4 m in front of the body (at -Y, looking along +Y), 1 m up.
Camera front_camera() {
  Camera c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 700;
  c.cx = 319.5;
  c.cy = 239.5;
  c.world_to_camera.setIdentity();
  c.world_to_camera.topLeftCorner<3, 3>() << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  c.world_to_camera.topRightCorner<3, 1>() << 0, 1, 4;
  return c;
}

// A body walking sideways with its arms swinging: frame fi of 21.
Kinematics pose_at(const Model& m, int fi) {
  Pose p = identity_pose(m);
  p.root_position = m.rest_root_position + Eigen::Vector3d(0.02 * fi, 0, 0);
  const double a = 0.6 * std::sin(0.3 * fi);
  p.rotations[m.find("upperarm_l")] = Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()));
  p.rotations[m.find("upperarm_r")] = Eigen::Quaterniond(Eigen::AngleAxisd(-a, Eigen::Vector3d::UnitX()));
  p.rotations[m.find("thigh_l")] = Eigen::Quaterniond(Eigen::AngleAxisd(-0.5 * a, Eigen::Vector3d::UnitX()));
  p.rotations[m.find("thigh_r")] = Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * a, Eigen::Vector3d::UnitX()));
  Kinematics k;
  forward_kinematics(m, p, k);
  return k;
}

// Where the network puts each bound landmark: the rig point moved by `shift` (link frame).
LandmarkObservation network_frame(const Model& m, const Camera& c, const std::vector<LandmarkBinding>& b,
                            const Kinematics& k, const Eigen::Vector3d& shift) {
  LandmarkObservation f;
  f.found = true;
  f.score = 1;
  for (int i = 0; i < kLandmarkCount; ++i) {
    f.pixel[i] = Eigen::Vector2d(-1000, -1000);
    f.visibility[i] = f.presence[i] = 0;
  }
  for (const LandmarkBinding& bd : b) {
    double u = 0, v = 0;
    EXPECT_TRUE(c.project(binding_point(k, bd.link, bd.base + shift), &u, &v)) << m.links[bd.link].name;
    f.pixel[bd.landmark] = Eigen::Vector2d(u, v);
    f.visibility[bd.landmark] = f.presence[bd.landmark] = 0.95;
  }
  return f;
}

struct Scene {
  Model model = default_body();
  Camera camera = front_camera();
  std::vector<LandmarkBinding> bindings;
  std::vector<Kinematics> spline;
  std::vector<char> is_key;
  std::vector<LandmarkObservation> frames;
  const Eigen::Vector3d shift{0.03, 0.0, 0.02};  // across the ray: measurable at the keys
  Scene() {
    bindings = bind_landmarks(model, nullptr);
    for (int fi = 0; fi < 21; ++fi) {
      spline.push_back(pose_at(model, fi));
      is_key.push_back(fi % 10 == 0);
      frames.push_back(network_frame(model, camera, bindings, spline.back(), shift));
    }
  }
  const LandmarkTarget* target(const std::vector<LandmarkTarget>& ts, int landmark) const {
    for (const LandmarkTarget& t : ts)
      if (t.landmark == landmark) return &t;
    return nullptr;
  }
  // How far target t's point projects, at frame fi's true pose, from the pixel it is pulled to.
  double miss(const LandmarkTarget& t, int fi) const {
    double u = 0, v = 0;
    EXPECT_TRUE(camera.project(binding_point(spline[fi], t.link, t.point), &u, &v));
    return std::hypot(u - t.u, v - t.v);
  }
};

TEST(LandmarkTargets, DefaultBodyBindsTwentyOneLandmarks) {
  std::vector<std::string> unbound;
  const std::vector<LandmarkBinding> b = bind_landmarks(default_body(), &unbound);
  EXPECT_EQ(b.size(), 21u);
  EXPECT_TRUE(unbound.empty());
  for (const LandmarkBinding& bd : b) {
    if (bd.landmark == 11) {
      EXPECT_EQ(bd.mirror, 12);
    }
  }
}

TEST(LandmarkTargets, BodyWithoutHandsPutsTheWristAtTheForearmsEnd) {
  const Model full = default_body();
  nlohmann::json j = body_to_json(full);
  nlohmann::json kept = nlohmann::json::array();
  for (const auto& l : j["links"])
    if (l["name"] != "hand_l" && l["name"] != "hand_r" && l["name"] != "head") kept.push_back(l);
  j["links"] = kept;
  const Model m = body_from_json(j);
  std::vector<std::string> unbound;
  const std::vector<LandmarkBinding> b = bind_landmarks(m, &unbound);
  bool wrist = false;
  for (const LandmarkBinding& bd : b)
    if (bd.landmark == 15) {
      wrist = true;
      EXPECT_EQ(m.links[bd.link].name, "forearm_l");
      EXPECT_TRUE(bd.base.isApprox(m.links[bd.link].tip));
    }
  EXPECT_TRUE(wrist);
  ASSERT_EQ(unbound.size(), 5u);  // nose, both eyes, both ears: no head link
  EXPECT_NE(unbound[0].find("no link 'head'"), std::string::npos) << unbound[0];
}

TEST(LandmarkTargets, OffsetsMeasuredAtTheKeysCarryBetweenThem) {
  Scene s;
  LandmarkTargetStats st;
  const auto t = landmark_targets(s.model, s.camera, s.bindings, s.spline, s.is_key, s.frames,
                                  LandmarkTargetOptions{}, &st);
  EXPECT_EQ(st.frames_used, 21);
  EXPECT_EQ(st.swapped_sides, 0);
  EXPECT_EQ(st.outliers, 0);
  EXPECT_EQ(st.key_offsets, 3 * 21);
  double worst = 0;
  for (int fi = 0; fi < 21; ++fi) {
    ASSERT_EQ(t[fi].size(), 21u) << fi;
    for (const LandmarkTarget& x : t[fi]) worst = std::max(worst, s.miss(x, fi));
  }
  EXPECT_LT(worst, 1.0);  // the rig's own point would miss by the shift, ~5 px
}

TEST(LandmarkTargets, SwappedSidesAreSwappedBack) {
  Scene s;
  for (int fi = 3; fi <= 7; ++fi) {
    LandmarkObservation& f = s.frames[fi];
    for (const LandmarkBinding& bd : s.bindings)
      if (bd.mirror >= 0 && bd.landmark < bd.mirror) {
        std::swap(f.pixel[bd.landmark], f.pixel[bd.mirror]);
      }
  }
  LandmarkTargetStats st;
  const auto t = landmark_targets(s.model, s.camera, s.bindings, s.spline, s.is_key, s.frames,
                                  LandmarkTargetOptions{}, &st);
  EXPECT_GE(st.swapped_sides, 5 * 2);  // arms and legs in each of five frames
  for (int fi = 3; fi <= 7; ++fi)
    for (int lm : {11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32}) {
      const LandmarkTarget* x = s.target(t[fi], lm);
      ASSERT_NE(x, nullptr) << fi << " " << lm;
      EXPECT_LT(s.miss(*x, fi), 1.0) << fi << " " << landmark_names()[lm];
    }
}

TEST(LandmarkTargets, OutliersAndUnseenLandmarksGiveNoTarget) {
  Scene s;
  s.frames[5].pixel[15] += Eigen::Vector2d(150, -120);  // the left wrist far off
  s.frames[6].visibility[27] = 0.2;                     // the left ankle hidden
  s.frames[8].found = false;                            // no person
  LandmarkTargetStats st;
  const auto t = landmark_targets(s.model, s.camera, s.bindings, s.spline, s.is_key, s.frames,
                                  LandmarkTargetOptions{}, &st);
  EXPECT_EQ(st.outliers, 1);
  EXPECT_EQ(s.target(t[5], 15), nullptr);
  EXPECT_NE(s.target(t[5], 16), nullptr);
  EXPECT_EQ(s.target(t[6], 27), nullptr);
  EXPECT_TRUE(t[8].empty());
  EXPECT_EQ(st.frames_used, 20);
}

}  // namespace
}  // namespace kagami

namespace kagami {
namespace {

// The landmarks a perfect network would give for pose `truth`: each bound point's pixel, and its
// camera-axes position relative to the hips' centre as the world landmarks.
LandmarkObservation perfect_observation(const Model& m, const Camera& c, const Kinematics& k) {
  LandmarkObservation o;
  o.found = true;
  o.score = 1;
  o.has_world = true;
  for (int i = 0; i < kLandmarkCount; ++i) {
    o.pixel[i] = Eigen::Vector2d(-1, -1);
    o.world[i].setZero();
  }
  for (const LandmarkBinding& bd : bind_landmarks(m, nullptr)) {
    // The shoulders as BlazePose places them, nearer the middle than the rig's joints, and the
    // face's points on the face, in front of and below the head's middle (+x left, -y forward).
    Eigen::Vector3d p = bd.base;
    if (bd.landmark == 11 || bd.landmark == 12) p.x() += p.x() > 0 ? -0.04 : 0.04;
    if (bd.landmark == 0) p += Eigen::Vector3d(0, -0.10, -0.085);
    if (bd.landmark == 2 || bd.landmark == 5) p += Eigen::Vector3d(bd.landmark == 2 ? 0.03 : -0.03, -0.08, -0.055);
    if (bd.landmark == 7 || bd.landmark == 8) p += Eigen::Vector3d(bd.landmark == 7 ? 0.075 : -0.075, 0, -0.06);
    const Eigen::Vector3d w = binding_point(k, bd.link, p);
    double u = 0, v = 0;
    EXPECT_TRUE(c.project(w, &u, &v));
    o.pixel[bd.landmark] = Eigen::Vector2d(u, v);
    o.world[bd.landmark] = c.world_to_camera.topLeftCorner<3, 3>() * w;
    o.visibility[bd.landmark] = o.presence[bd.landmark] = 0.99;
  }
  const Eigen::Vector3d hips = 0.5 * (o.world[23] + o.world[24]);
  for (int i = 0; i < kLandmarkCount; ++i) o.world[i] -= hips;
  return o;
}

double mpjpe(const Model& m, const Pose& a, const Pose& b) {
  Kinematics ka, kb;
  forward_kinematics(m, a, ka);
  forward_kinematics(m, b, kb);
  double sum = 0;
  for (int l = 0; l < m.size(); ++l) sum += (ka.joint[l] - kb.joint[l]).norm() + (ka.tip[l] - kb.tip[l]).norm();
  return sum / (2 * m.size());
}

Pose turned_pose(const Model& m, double yaw, double arm) {
  Pose p = identity_pose(m);
  p.root_position = m.rest_root_position + Eigen::Vector3d(0.3, 0.5, 0);
  p.rotations[0] = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  p.rotations[m.find("upperarm_l")] = Eigen::Quaterniond(Eigen::AngleAxisd(arm, Eigen::Vector3d::UnitY()));
  p.rotations[m.find("forearm_l")] = Eigen::Quaterniond(Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitX()));
  p.rotations[m.find("thigh_r")] = Eigen::Quaterniond(Eigen::AngleAxisd(-0.5, Eigen::Vector3d::UnitX()));
  p.rotations[m.find("shin_r")] = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()));
  return p;
}

TEST(AutoPose, FitsAPoseFromPerfectLandmarksWithoutKeys) {
  const Model m = default_body();
  const Camera c = front_camera();
  const Pose truth = turned_pose(m, 0.4, -0.9);
  Kinematics k;
  forward_kinematics(m, truth, k);
  const PoseFitResult r = fit_pose_to_landmarks(m, c, perfect_observation(m, c, k), nullptr);
  EXPECT_FALSE(r.swapped);
  EXPECT_EQ(r.landmarks_used, 21);
  EXPECT_LT(r.rms_px, 2.0);
  EXPECT_LT(mpjpe(m, r.pose, truth), 0.03);  // the rest pose is 0.2 m off
  EXPECT_GT(mpjpe(m, identity_pose(m), truth), 0.2);
}

TEST(AutoPose, NeighbouringKeysDecideWhichWayThePersonFaces) {
  const Model m = default_body();
  const Camera c = front_camera();
  const Pose truth = turned_pose(m, M_PI - 0.3, -0.6);  // seen from behind
  Kinematics k;
  forward_kinematics(m, truth, k);
  LandmarkObservation o = perfect_observation(m, c, k);
  // The network takes the person as facing the camera: its left and right are swapped.
  for (const LandmarkBinding& bd : bind_landmarks(m, nullptr))
    if (bd.mirror > bd.landmark) {
      std::swap(o.pixel[bd.landmark], o.pixel[bd.mirror]);
      std::swap(o.world[bd.landmark], o.world[bd.mirror]);
    }
  const Pose prior = turned_pose(m, M_PI - 0.1, -0.3);
  const PoseFitResult r = fit_pose_to_landmarks(m, c, o, &prior);
  EXPECT_TRUE(r.swapped);
  EXPECT_LT(mpjpe(m, r.pose, truth), 0.04);
}

TEST(AutoPose, AFrameWithoutAPersonOrHipsIsRefused) {
  const Model m = default_body();
  const Camera c = front_camera();
  LandmarkObservation none;
  EXPECT_THROW(fit_pose_to_landmarks(m, c, none, nullptr), PoseFitError);
  Kinematics k;
  forward_kinematics(m, turned_pose(m, 0, 0), k);
  LandmarkObservation o = perfect_observation(m, c, k);
  o.visibility[23] = o.visibility[24] = 0.1;
  try {
    fit_pose_to_landmarks(m, c, o, nullptr);
    FAIL() << "no error";
  } catch (const PoseFitError& e) {
    EXPECT_NE(std::string(e.what()).find("no hips"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kagami
