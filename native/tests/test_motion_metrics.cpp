// The motion file round trip (contract fields, optional spline and error) and the scores
// kagami-eval reports: zero against itself, known values for known offsets.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "kagami/body.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"

namespace {

kagami::Camera front_camera() {
  return kagami::camera_from_json(
      nlohmann::json::parse(R"({"width": 640, "height": 480, "fx": 800, "fy": 800,
        "cx": 319.5, "cy": 239.5,
        "world_to_camera": [[1,0,0,0],[0,0,-1,1.2],[0,1,0,5],[0,0,0,1]]})"),
      "camera");
}

// A walk-like motion: the root moves along X and the knees bend, frame by frame.
kagami::Motion sample_motion(const kagami::Model& model, int frames) {
  kagami::Motion m;
  m.fps = 30;
  for (int f = 1; f <= frames; ++f) {
    kagami::MotionFrame mf;
    mf.frame = f;
    mf.pose = kagami::identity_pose(model);
    mf.pose.root_position = Eigen::Vector3d(0.03 * f, 0, 0.95);
    const double bend = 0.4 * std::sin(0.3 * f);
    mf.pose.rotations[model.find("shin_l")] =
        Eigen::Quaterniond(Eigen::AngleAxisd(bend, Eigen::Vector3d::UnitX()));
    mf.error = 0.01 * f;
    m.frames.push_back(mf);
  }
  kagami::compute_joints(model, m);
  return m;
}

std::string temp_path(const char* name) { return std::string(::testing::TempDir()) + "/" + name; }

}  // namespace

TEST(Motion, RoundTripsWithJointsErrorAndSpline) {
  const kagami::Model model = kagami::default_body(1.75, 70);
  kagami::Motion m = sample_motion(model, 12);
  std::vector<kagami::Keyframe> keys;
  for (int f : {1, 6, 12}) keys.push_back({f, m.frames[f - 1].pose});
  m.spline = kagami::make_keyframe_spline(model, keys, kagami::TangentRule::CatmullRom);
  m.report = {{"seconds", 1.5}};
  const std::string path = temp_path("motion_roundtrip.json");
  kagami::write_motion(path, model, m);

  const nlohmann::json j = kagami::read_json_file(path);
  EXPECT_EQ(j["format"], "kagami-motion/1");
  ASSERT_EQ(j["frames"].size(), 12u);
  EXPECT_TRUE(j["frames"][0]["joints"].contains("foot_r"));
  EXPECT_TRUE(j["frames"][0]["tips"].contains("head"));

  const kagami::Motion back = kagami::read_motion(path, model);
  ASSERT_EQ(back.frames.size(), m.frames.size());
  for (size_t f = 0; f < m.frames.size(); ++f) {
    EXPECT_NEAR(back.frames[f].error, m.frames[f].error, 1e-12);
    for (int i = 0; i < model.size(); ++i) {
      EXPECT_LT((back.frames[f].joints[i] - m.frames[f].joints[i]).norm(), 1e-9);
    }
  }
  ASSERT_TRUE(back.spline.has_value());
  const kagami::Pose p = back.spline->evaluate(model, 4.5);
  const kagami::Pose q = m.spline->evaluate(model, 4.5);
  EXPECT_LT((p.root_position - q.root_position).norm(), 1e-12);
  EXPECT_EQ(back.report["seconds"], 1.5);
  std::remove(path.c_str());
}

TEST(Motion, ReadErrorsNameTheFileAndField) {
  const kagami::Model model = kagami::default_body(1.75, 70);
  try {
    kagami::read_motion(temp_path("does_not_exist.json"), model);
    FAIL() << "no error";
  } catch (const kagami::MotionError& e) {
    EXPECT_NE(std::string(e.what()).find("does_not_exist.json: cannot be read"), std::string::npos);
  }
  const std::string path = temp_path("motion_bad.json");
  std::ofstream(path) << R"({"format": "kagami-motion/1", "frames": [{"frame": 3,
      "root_position": [0,0,1], "root_rotation": [1,0,0,0], "rotations": {}},
      {"frame": 2, "root_position": [0,0,1], "root_rotation": [1,0,0,0], "rotations": {}}]})";
  try {
    kagami::read_motion(path, model);
    FAIL() << "no error";
  } catch (const kagami::MotionError& e) {
    EXPECT_NE(std::string(e.what()).find("frames[1].frame: frames must be in increasing order"),
              std::string::npos)
        << e.what();
  }
  std::remove(path.c_str());
}

TEST(Metrics, ZeroAgainstItselfAndExactForAKnownShift) {
  const kagami::Model model = kagami::default_body(1.75, 70);
  const kagami::Camera cam = front_camera();
  const kagami::Motion truth = sample_motion(model, 20);
  const std::set<int> keys = {1, 10, 20};
  const kagami::Score self = kagami::score_motion(model, cam, keys, truth, truth);
  EXPECT_EQ(self.frames, 17);
  EXPECT_EQ(self.jitter_frames, 17);
  EXPECT_DOUBLE_EQ(self.mpjpe_mm, 0.0);
  EXPECT_DOUBLE_EQ(self.error_2d_px, 0.0);
  EXPECT_DOUBLE_EQ(self.jitter_mm, 0.0);
  EXPECT_DOUBLE_EQ(self.depth_mm, 0.0);

  // Every joint 2 cm up on every frame: MPJPE 20 mm, no jitter, 2-D error fx*0.02/depth.
  kagami::Motion shifted = truth;
  for (auto& f : shifted.frames) {
    for (auto& p : f.joints) p.z() += 0.02;
  }
  const kagami::Score s = kagami::score_motion(model, cam, keys, truth, shifted);
  EXPECT_NEAR(s.mpjpe_mm, 20.0, 1e-9);
  EXPECT_NEAR(s.jitter_mm, 0.0, 1e-9);
  EXPECT_GT(s.error_2d_px, 800 * 0.02 / 5.5);
  EXPECT_LT(s.error_2d_px, 800 * 0.02 / 4.5);
  EXPECT_NEAR(s.depth_mm, 0.0, 1e-9);  // across the view: no depth error

  // Every joint 3 cm further from the camera (its axis is world +Y): all of it is depth error.
  kagami::Motion deeper = truth;
  for (auto& f : deeper.frames) {
    for (auto& p : f.joints) p.y() += 0.03;
  }
  const kagami::Score d = kagami::score_motion(model, cam, keys, truth, deeper);
  EXPECT_NEAR(d.mpjpe_mm, 30.0, 1e-9);
  EXPECT_NEAR(d.depth_mm, 30.0, 1e-9);
  EXPECT_NEAR(d.links[3].depth_mm, 30.0, 1e-9);
  // A whole-body shift is all offset, none of it pose; the shift up is across the view.
  EXPECT_NEAR(d.offset_mm, 30.0, 1e-9);
  EXPECT_NEAR(d.offset_depth_mm, 30.0, 1e-9);
  EXPECT_NEAR(d.pose_mm, 0.0, 1e-9);
  EXPECT_NEAR(s.offset_mm, 20.0, 1e-9);
  EXPECT_NEAR(s.offset_depth_mm, 0.0, 1e-9);
  EXPECT_DOUBLE_EQ(self.offset_mm, 0.0);
  EXPECT_DOUBLE_EQ(self.pose_mm, 0.0);

  // One frame 1 cm off: jitter appears on it and its neighbours.
  kagami::Motion bumped = truth;
  for (auto& p : bumped.frames[7].joints) p.x() += 0.01;
  const kagami::Score b = kagami::score_motion(model, cam, keys, truth, bumped);
  EXPECT_NEAR(b.mpjpe_mm, 10.0 / 17, 1e-9);
  EXPECT_NEAR(b.jitter_mm, (20.0 + 10.0 + 10.0) / 17, 1e-9);

  // One joint 17 cm off on every frame (17 links): the whole body's mean moves 1 cm, the pose
  // error is the rest — 16 joints 1 cm off the mean, that one 16 cm.
  kagami::Motion one = truth;
  for (auto& f : one.frames) f.joints[3].x() += 0.17;
  const kagami::Score o = kagami::score_motion(model, cam, keys, truth, one);
  ASSERT_EQ(model.links.size(), 17u);
  EXPECT_NEAR(o.mpjpe_mm, 10.0, 1e-9);
  EXPECT_NEAR(o.offset_mm, 10.0, 1e-9);
  EXPECT_NEAR(o.pose_mm, (16 * 10.0 + 160.0) / 17, 1e-9);

  EXPECT_THROW(kagami::score_motion(model, cam, {1, 2}, sample_motion(model, 2), truth),
               kagami::ScoreError);
}
