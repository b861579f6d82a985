// The committed sample shots honour the contracts: every truth frame's joints equal forward
// kinematics of its own rotations, the truth scores 0 against itself, and the keyframe spline
// (the baseline) scores clearly above 0, more so with keys further apart.
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "kagami/kinematics.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace {

const std::string kSamples = std::string(KAGAMI_SOURCE_DIR) + "/samples/";

std::set<int> key_frames(const kagami::Shot& shot) {
  std::set<int> keys;
  for (const auto& k : shot.keyframes) keys.insert(k.frame);
  return keys;
}

// The truth's poses at every K-th frame (first and last included) as keyframes, interpolated.
kagami::Motion rekeyed_baseline(const kagami::Shot& shot, const kagami::Motion& truth, int every,
                                std::set<int>* keys) {
  std::vector<kagami::Keyframe> keyframes;
  for (const auto& f : truth.frames) {
    if ((f.frame - truth.frames.front().frame) % every == 0 || &f == &truth.frames.back()) {
      keyframes.push_back({f.frame, f.pose});
      keys->insert(f.frame);
    }
  }
  const kagami::MotionSpline spline =
      kagami::make_keyframe_spline(shot.body, keyframes, kagami::TangentRule::CatmullRom);
  kagami::Motion m;
  for (const auto& f : truth.frames) {
    kagami::MotionFrame mf;
    mf.frame = f.frame;
    mf.pose = spline.evaluate(shot.body, f.frame);
    m.frames.push_back(mf);
  }
  kagami::compute_joints(shot.body, m);
  return m;
}

}  // namespace

class SampleShot : public ::testing::TestWithParam<std::string> {};

TEST_P(SampleShot, TruthJointsAreForwardKinematicsOfItsRotations) {
  const kagami::Shot shot = kagami::load_shot(kSamples + GetParam() + "/shot.json");
  const nlohmann::json doc = kagami::read_json_file(kSamples + GetParam() + "/truth.json");
  const kagami::Motion truth = kagami::motion_from_json(shot.body, doc, "truth.json");
  ASSERT_EQ(truth.frames.front().frame, shot.frame_begin);
  ASSERT_EQ(truth.frames.back().frame, shot.frame_end);
  ASSERT_EQ(static_cast<int>(truth.frames.size()), shot.frame_end - shot.frame_begin + 1);
  kagami::Kinematics kin;
  double worst = 0;
  for (size_t n = 0; n < truth.frames.size(); ++n) {
    forward_kinematics(shot.body, truth.frames[n].pose, kin);
    for (int i = 0; i < shot.body.size(); ++i) {
      const auto& name = shot.body.links[i].name;
      const auto& j = doc["frames"][n]["joints"][name];
      const auto& t = doc["frames"][n]["tips"][name];
      worst = std::max(worst, (kin.joint[i] - Eigen::Vector3d(j[0], j[1], j[2])).norm());
      worst = std::max(worst, (kin.tip[i] - Eigen::Vector3d(t[0], t[1], t[2])).norm());
    }
  }
  // The truth is read off Blender's posed rig (single precision): agree to 0.05 mm.
  EXPECT_LT(worst, 5e-5) << "metres between the file's joints/tips and forward kinematics";
}

TEST_P(SampleShot, TruthScoresZeroAgainstItselfAndTheBaselineGrowsWithKeySpacing) {
  const kagami::Shot shot = kagami::load_shot(kSamples + GetParam() + "/shot.json");
  const kagami::Motion truth =
      kagami::read_motion(kSamples + GetParam() + "/truth.json", shot.body);
  const kagami::Score self =
      kagami::score_motion(shot.body, shot.camera, key_frames(shot), truth, truth);
  EXPECT_EQ(self.mpjpe_mm, 0.0);
  EXPECT_EQ(self.error_2d_px, 0.0);
  EXPECT_EQ(self.jitter_mm, 0.0);

  std::set<int> keys8, keys16;
  const kagami::Motion base8 = rekeyed_baseline(shot, truth, 8, &keys8);
  const kagami::Motion base16 = rekeyed_baseline(shot, truth, 16, &keys16);
  const kagami::Score s8 = kagami::score_motion(shot.body, shot.camera, keys8, truth, base8);
  const kagami::Score s16 = kagami::score_motion(shot.body, shot.camera, keys16, truth, base16);
  EXPECT_GT(s8.mpjpe_mm, 5.0);
  EXPECT_GT(s16.mpjpe_mm, 1.3 * s8.mpjpe_mm);
}

INSTANTIATE_TEST_SUITE_P(Samples, SampleShot, ::testing::Values("tiny", "walk", "hard"));
