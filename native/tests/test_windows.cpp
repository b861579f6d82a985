// A long range solved in windows split at keys (setting window_frames): where it splits, that each
// window is the solve of its own range, and that the joined motion is one motion whose spline
// gives its frames, beating the keyframe spline on the tiny rendered clip.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "kagami/landmarks.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "kagami/solver.hpp"
#include "solve/windows.hpp"

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";

kagami::Shot shot_with_keys(int begin, int end, const std::vector<int>& keys) {
  kagami::Shot shot;
  shot.frame_begin = begin;
  shot.frame_end = end;
  for (int k : keys) shot.keyframes.push_back({k, kagami::Pose()});
  return shot;
}

using Windows = std::vector<std::pair<int, int>>;

TEST(Windows, SplitAtTheKeysNearestAnEvenSplit) {
  std::vector<int> keys;
  for (int k = 1; k <= 3000; k += 10) keys.push_back(k);
  keys.push_back(3000);
  const kagami::Shot shot = shot_with_keys(1, 3000, keys);
  // 3000 frames in windows of 500: six, each ending on a key near a sixth.
  EXPECT_EQ(kagami::solve_windows(shot, 500),
            (Windows{{1, 501}, {501, 1001}, {1001, 1501}, {1501, 2001}, {2001, 2501}, {2501, 3000}}));
  // Not longer than a window, or no window asked: the whole range.
  EXPECT_EQ(kagami::solve_windows(shot, 3000), (Windows{{1, 3000}}));
  EXPECT_EQ(kagami::solve_windows(shot, 0), (Windows{{1, 3000}}));
  // Keys only at the ends (and the range past them): nothing to split at.
  EXPECT_EQ(kagami::solve_windows(shot_with_keys(1, 900, {5, 890}), 100), (Windows{{1, 900}}));
  // Uneven keys: the nearest to each even split, every window with two keys or more.
  EXPECT_EQ(kagami::solve_windows(shot_with_keys(1, 1000, {1, 40, 700, 720, 1000}), 300),
            (Windows{{1, 40}, {40, 700}, {700, 720}, {720, 1000}}));
  EXPECT_EQ(kagami::solve_windows(shot_with_keys(1, 1000, {1, 40, 1000}), 300),
            (Windows{{1, 40}, {40, 1000}}));
}

TEST(Windows, TheWindowShotKeepsItsRangeAndKeys) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");  // keys 1 9 17 24
  const kagami::Shot part = kagami::window_shot(shot, 9, 24);
  EXPECT_EQ(part.frame_begin, 9);
  EXPECT_EQ(part.frame_end, 24);
  ASSERT_EQ(part.keyframes.size(), 3u);
  EXPECT_EQ(part.keyframes.front().frame, 9);
  EXPECT_EQ(part.keyframes.back().frame, 24);
}

double max_pose_difference(const kagami::Pose& a, const kagami::Pose& b) {
  double d = (a.root_position - b.root_position).cwiseAbs().maxCoeff();
  for (size_t l = 0; l < a.rotations.size(); ++l)
    d = std::max(d, 1.0 - std::abs(a.rotations[l].dot(b.rotations[l])));  // sign-blind
  return d;
}

TEST(Windows, EachWindowIsTheSolveOfItsOwnRange) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  // A short schedule (the same in every solve here): the windows' bookkeeping is what is tested.
  const nlohmann::json quick = {{"max_iterations", 1}, {"joint_iterations", 2}};
  nlohmann::json windowed = quick;
  windowed["window_frames"] = 12;
  const kagami::Motion whole = kagami::solve_motion(
      shot, kagami::resolve_settings(shot, "default", windowed), kagami::SolveOptions());
  ASSERT_TRUE(whole.report.contains("windows"));
  const auto& windows = whole.report["windows"];
  ASSERT_EQ(windows.size(), 2u);
  EXPECT_EQ(windows[0]["frames"], nlohmann::json({1, 9}));
  EXPECT_EQ(windows[1]["frames"], nlohmann::json({9, 24}));
  EXPECT_EQ(whole.report["frames"], 24);

  ASSERT_EQ(whole.frames.size(), 24u);
  for (size_t i = 0; i < whole.frames.size(); ++i) EXPECT_EQ(whole.frames[i].frame, 1 + int(i));
  for (const auto& w : windows) {
    const int a = w["frames"][0], b = w["frames"][1];
    const kagami::Shot part = kagami::window_shot(shot, a, b);
    const kagami::Motion alone = kagami::solve_motion(
        part, kagami::resolve_settings(part, "default", quick), kagami::SolveOptions());
    ASSERT_EQ(alone.frames.size(), size_t(b - a + 1));
    for (const kagami::MotionFrame& f : alone.frames) {
      if (f.frame == a && a != shot.frame_begin) continue;  // the shared key: the earlier window's
      const kagami::MotionFrame* j = whole.find(f.frame);
      ASSERT_NE(j, nullptr);
      EXPECT_LT(max_pose_difference(f.pose, j->pose), 1e-12) << "frame " << f.frame;
      EXPECT_TRUE(f.error == j->error || (std::isnan(f.error) && std::isnan(j->error)))
          << "frame " << f.frame;
    }
  }

  // The joined spline is one curve through every frame of the motion, the keys on it exactly.
  ASSERT_TRUE(whole.spline.has_value());
  const std::vector<double>& knots = whole.spline->root_position.knots;
  EXPECT_EQ(knots.front(), 1);
  EXPECT_EQ(knots.back(), 24);
  EXPECT_EQ(std::set<double>(knots.begin(), knots.end()).size(), knots.size());
  for (const kagami::MotionFrame& f : whole.frames) {
    EXPECT_LT(max_pose_difference(whole.spline->evaluate(shot.body, f.frame), f.pose), 1e-9)
        << "frame " << f.frame;
  }
  for (const kagami::Keyframe& k : shot.keyframes)
    EXPECT_LT(max_pose_difference(whole.find(k.frame)->pose, k.pose), 1e-9) << "key " << k.frame;
}

TEST(Windows, AWindowedSolveBeatsTheKeyframeSpline) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  std::set<int> keys;
  for (const auto& k : shot.keyframes) keys.insert(k.frame);
  kagami::SolveOptions interpolate;
  interpolate.interpolate_only = true;
  const kagami::SolverSettings settings =
      kagami::resolve_settings(shot, "default", {{"window_frames", 12}});
  const kagami::Motion baseline = kagami::solve_motion(shot, settings, interpolate);
  const kagami::Motion solved = kagami::solve_motion(shot, settings, kagami::SolveOptions());
  const double base_mm = kagami::score_motion(shot.body, shot.camera, keys, truth, baseline).mpjpe_mm;
  const double mm = kagami::score_motion(shot.body, shot.camera, keys, truth, solved).mpjpe_mm;
  std::printf("tiny in two windows: baseline %.2f mm, solved %.2f mm\n", base_mm, mm);
  EXPECT_LT(mm, 0.8 * base_mm);  // at once: 0.61 of the baseline
  EXPECT_EQ(solved.report["windows"].size(), 2u);
}

TEST(Windows, TheLandmarksAreMadeOnceForTheWholeRange) {
#ifdef KAGAMI_NO_LANDMARK_MODELS
  GTEST_SKIP() << "built without the landmark models";
#endif
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::SolverSettings s = kagami::resolve_settings(
      shot, "", {{"landmarks", 3e-4}, {"max_iterations", 0}, {"joint_iterations", 2}, {"window_frames", 12}});
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "kagami_windows_landmarks";
  std::filesystem::remove_all(dir);
  kagami::SolveOptions options;
  options.landmarks_path = (dir / "tiny.landmarks.json").string();
  const kagami::Motion first = kagami::solve_motion(shot, s, options);
  ASSERT_EQ(first.report.at("windows").size(), 2u);
  const kagami::Landmarks file = kagami::read_landmarks(options.landmarks_path);
  EXPECT_EQ(file.frame_begin, 1);  // the whole range, not a window's
  EXPECT_EQ(file.frame_end, 24);
  const nlohmann::json& rep = first.report.at("landmarks");
  EXPECT_TRUE(rep.at("made").get<bool>());
  ASSERT_EQ(rep.at("per_frame_px").size(), 24u);
  const kagami::Motion second = kagami::solve_motion(shot, s, options);
  EXPECT_FALSE(second.report.at("landmarks").at("made").get<bool>());
  std::filesystem::remove_all(dir);
}

}  // namespace
