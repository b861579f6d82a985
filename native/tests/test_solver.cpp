// The motion solver on rendered clips with known truth: it must beat the keyframe spline by a
// margin, keep the artist's keyframes exactly, report its work, and stop promptly on cancel.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <set>

#include "kagami/footage.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "kagami/solver.hpp"
#include "solver_synthetic.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";

std::set<int> key_frames(const kagami::Shot& shot) {
  std::set<int> keys;
  for (const auto& k : shot.keyframes) keys.insert(k.frame);
  return keys;
}

double mpjpe(const kagami::Shot& shot, const kagami::Motion& truth, const kagami::Motion& m) {
  return kagami::score_motion(shot.body, shot.camera, key_frames(shot), truth, m).mpjpe_mm;
}

struct Solved {
  kagami::Motion baseline, solved;
  double baseline_mm, solved_mm;
};

Solved solve_both(const kagami::Shot& shot, const kagami::Motion& truth, const std::string& mode) {
  Solved s;
  kagami::SolveOptions interpolate;
  interpolate.interpolate_only = true;
  const kagami::SolverSettings settings = kagami::resolve_settings(shot, mode);
  s.baseline = kagami::solve_motion(shot, settings, interpolate);
  s.solved = kagami::solve_motion(shot, settings, kagami::SolveOptions());
  s.baseline_mm = mpjpe(shot, truth, s.baseline);
  s.solved_mm = mpjpe(shot, truth, s.solved);
  return s;
}

TEST(Solver, TinyRenderedClipBeatsTheKeyframeSpline) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  const Solved s = solve_both(shot, truth, "default");
  std::printf("tiny: baseline %.2f mm, solved %.2f mm in %.2f s\n", s.baseline_mm, s.solved_mm,
              s.solved.report["seconds"].get<double>());
  EXPECT_LT(s.solved_mm, 0.8 * s.baseline_mm);  // 0.61 when last measured (keys every 8)

  // Every frame is there; keyframes are exactly the artist's.
  ASSERT_EQ(s.solved.frames.size(), 24u);
  for (const auto& key : shot.keyframes) {
    const kagami::MotionFrame* f = s.solved.find(key.frame);
    ASSERT_NE(f, nullptr);
    EXPECT_LT((f->pose.root_position - key.pose.root_position).norm(), 1e-9) << key.frame;
    for (int l = 0; l < shot.body.size(); ++l) {
      EXPECT_GT(std::abs(f->pose.rotations[l].dot(key.pose.rotations[l])), 1 - 1e-9)
          << key.frame << " " << shot.body.links[l].name;
    }
  }
  // The optimised spline is the motion: its knots include the keyframes, and it evaluates to
  // the frames written.
  ASSERT_TRUE(s.solved.spline.has_value());
  const auto& knots = s.solved.spline->root_position.knots;
  for (const auto& key : shot.keyframes) {
    EXPECT_NE(std::find(knots.begin(), knots.end(), double(key.frame)), knots.end());
  }
  const kagami::Pose p12 = s.solved.spline->evaluate(shot.body, 12);
  EXPECT_LT((p12.root_position - s.solved.find(12)->pose.root_position).norm(), 1e-9);
  // Per-frame photometric error and the report.
  for (const auto& f : s.solved.frames) {
    EXPECT_TRUE(std::isfinite(f.error)) << f.frame;
    EXPECT_GE(f.error, 0);
    EXPECT_LT(f.error, 0.5);
  }
  const auto& report = s.solved.report;
  EXPECT_GT(report["iterations"].get<int>(), 0);
  EXPECT_EQ(report["knot_spacing_frames"].get<int>(), 5);  // "auto" at 30 fps
  EXPECT_EQ(report["track_level"].get<int>(), 0);          // 320 pixels wide
  // "auto": the person is 143-191 px tall, under track_auto_height, so DIS runs down to the
  // full size between every pair of stops.
  ASSERT_EQ(report["track_finest_scales"].size(), shot.keyframes.size() - 1);
  for (const auto& scale : report["track_finest_scales"]) EXPECT_EQ(scale.get<int>(), 0);
  // The level-by-level pass (one entry per level of the body), then the joint refinement of
  // every link.
  ASSERT_EQ(report["levels"].size(), size_t(shot.body.max_level() + 2));
  EXPECT_TRUE(report["levels"].back().value("joint", false));
  EXPECT_GT(report["levels"].back()["residuals"]["tracks"].get<int>(), 0);
  for (const auto& level : report["levels"]) {
    EXPECT_TRUE(level["initial"].contains(level.value("joint", false) ? "tracks" : "photometric"));
    EXPECT_TRUE(level["final"].contains("torque"));
    EXPECT_TRUE(level["final"].contains("pose"));
    EXPECT_LE(level["final"]["total"].get<double>(),
              level["initial"]["total"].get<double>() + 1e-12);
  }
}

TEST(Solver, WithoutTheLevelPassTheJointRefinementStartsFromTheKeys) {
  // max_iterations 0: no level-by-level pass; the joint refinement alone, from the keyframe
  // spline, still beats it.
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  const kagami::SolverSettings settings =
      kagami::resolve_settings(shot, "default", nlohmann::json{{"max_iterations", 0}});
  const kagami::Motion solved = kagami::solve_motion(shot, settings, kagami::SolveOptions());
  const auto& levels = solved.report["levels"];
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_TRUE(levels[0].value("joint", false));
  EXPECT_LE(levels[0]["final"]["total"].get<double>(),
            levels[0]["initial"]["total"].get<double>() + 1e-12);
  kagami::SolveOptions interpolate;
  interpolate.interpolate_only = true;
  const double baseline = mpjpe(shot, truth, kagami::solve_motion(shot, settings, interpolate));
  const double mm = mpjpe(shot, truth, solved);
  std::printf("tiny without the level pass: baseline %.2f mm, solved %.2f mm\n", baseline, mm);
  EXPECT_LT(mm, 0.8 * baseline);
  // With retrack, a first joint refinement gives the motion the second tracks start from.
  const kagami::SolverSettings again = kagami::resolve_settings(
      shot, "default", nlohmann::json{{"max_iterations", 0}, {"retrack", true}});
  const kagami::Motion twice = kagami::solve_motion(shot, again, kagami::SolveOptions());
  ASSERT_EQ(twice.report["levels"].size(), 2u);
  EXPECT_TRUE(twice.report["levels"][0].value("joint", false));
  EXPECT_TRUE(twice.report["levels"][1].value("joint", false));
  EXPECT_GT(twice.report["retrack_seconds"].get<double>(), 0);
  EXPECT_LT(mpjpe(shot, truth, twice), 0.8 * baseline);
}

TEST(Solver, FramesPastTheLastKeyAreSolvedToo) {
  // The artist keyed the start but not the end: after the last key the keyframe spline stands
  // still while the person walks on. The solve follows the footage there (no prior holds the
  // depth to the standing spline's).
  kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  const int last = shot.keyframes.back().frame;
  shot.keyframes.pop_back();
  const int held = shot.keyframes.back().frame;
  ASSERT_EQ(last, shot.frame_end);
  const Solved s = solve_both(shot, truth, "default");
  auto error_after = [&](const kagami::Motion& m) {
    double sum = 0;
    int n = 0;
    for (int f = held + 1; f <= last; ++f) {
      const kagami::MotionFrame* a = m.find(f);
      const kagami::MotionFrame* t = truth.find(f);
      for (size_t l = 0; l < a->joints.size(); ++l, ++n)
        sum += (a->joints[l] - t->joints[l]).norm();
    }
    return 1000 * sum / n;
  };
  const double baseline = error_after(s.baseline), solved = error_after(s.solved);
  std::printf("tiny without its last key: frames %d-%d baseline %.1f mm, solved %.1f mm\n",
              held + 1, last, baseline, solved);
  EXPECT_LT(solved, 0.6 * baseline);
}

TEST(Solver, RetrackTracksAgainBeforeTheJointRefinement) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  const kagami::SolverSettings settings =
      kagami::resolve_settings(shot, "default", nlohmann::json{{"retrack", true}});
  ASSERT_TRUE(settings.retrack);
  double last_fraction = 0;
  bool second_tracks = false, solved_before = false, monotonic = true;
  kagami::SolveOptions options;
  options.progress = [&](const kagami::SolveProgress& p) {
    if (p.stage == "solve") solved_before = true;
    if (p.stage == "tracks" && solved_before) second_tracks = true;
    if (p.fraction + 1e-12 < last_fraction) monotonic = false;
    last_fraction = std::max(last_fraction, p.fraction);
  };
  const kagami::Motion solved = kagami::solve_motion(shot, settings, options);
  EXPECT_TRUE(second_tracks);
  EXPECT_TRUE(monotonic);
  const auto& levels = solved.report["levels"];
  ASSERT_GE(levels.size(), 2u);
  EXPECT_TRUE(levels[levels.size() - 1].value("joint", false));
  EXPECT_FALSE(levels[levels.size() - 2].value("joint", false));  // one joint refinement
  EXPECT_GT(solved.report["retrack_seconds"].get<double>(), 0);
  EXPECT_EQ(solved.report["track_level"].get<int>(), 0);  // the second pass's, at full size
  kagami::SolveOptions interpolate;
  interpolate.interpolate_only = true;
  const double baseline = mpjpe(shot, truth, kagami::solve_motion(shot, settings, interpolate));
  const double mm = mpjpe(shot, truth, solved);
  std::printf("tiny with retrack: baseline %.2f mm, solved %.2f mm\n", baseline, mm);
  EXPECT_LT(mm, 0.8 * baseline);  // 0.58 when last measured (0.61 without retrack)
}

TEST(Solver, PaperModeImprovesOnTheKeyframeSplineOfATexturedClip) {
  // Cylinders with texture rendered from a known walk-like motion, keys every 10 frames.
  const fs::path dir =
      fs::temp_directory_path() / ("kagami-test-solver-" + std::to_string(::getpid()));
  const std::string path = kagami::testing::write_synthetic_clip(dir.string(), 31, 160, 120, 10);
  const kagami::Shot shot = kagami::load_shot(path);
  const kagami::Motion truth = kagami::read_motion(dir.string() + "/truth.json", shot.body);
  const Solved paper = solve_both(shot, truth, "paper");
  std::printf("synthetic paper: baseline %.2f mm, solved %.2f mm\n", paper.baseline_mm,
              paper.solved_mm);
  EXPECT_LT(paper.solved_mm, 0.95 * paper.baseline_mm);
  fs::remove_all(dir);
}

TEST(Solver, TrackFinestScaleAutoFollowsThePersonsHeightInTheImage) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  // A short schedule: only the tracks' flow is looked at.
  const nlohmann::json quick = {{"max_iterations", 1}, {"joint_iterations", 0}};
  auto scales = [&](nlohmann::json overrides) {
    overrides.update(quick);
    const kagami::Motion m = kagami::solve_motion(
        shot, kagami::resolve_settings(shot, "default", overrides), kagami::SolveOptions());
    std::set<int> out;
    for (const auto& scale : m.report["track_finest_scales"]) out.insert(scale.get<int>());
    return out;
  };
  EXPECT_EQ(scales(nlohmann::json::object()), std::set<int>{0});      // 143-191 px < 256
  EXPECT_EQ(scales({{"track_auto_height", 100}}), std::set<int>{1});  // taller than 100 px
  EXPECT_EQ(scales({{"track_finest_scale", 2}}), std::set<int>{2});   // a number is kept
}

TEST(Solver, TracksCarriedOffByAnOccluderAreDroppedAtTheNextKey) {
  // A textured bar sweeps across the body in front of it, over the middle key: the tracks of
  // the points it covers there follow the bar and reach the next key far from their points.
  const fs::path dir =
      fs::temp_directory_path() / ("kagami-test-key-check-" + std::to_string(::getpid()));
  const std::string path = kagami::testing::write_synthetic_clip(
      dir.string(), 21, 160, 120, 10, {}, kagami::default_body(),
      [](const kagami::Model& m, int f) { return kagami::testing::synthetic_pose(m, f); }, 50,
      [](int f) { return 20.0 + 6.0 * (f - 1); });
  const kagami::Shot shot = kagami::load_shot(path);
  const kagami::Motion truth = kagami::read_motion(dir.string() + "/truth.json", shot.body);
  // The forward-backward tolerance fixed (track_consistency_relative 0), as when the check was
  // measured: growing with the step it lets tracks ride this bar's sharp, fast edge (6 px a
  // frame) farther, and the check then gains little here (36.6 against 36.8 mm). The background
  // pull off as well: with it the check loses on this clip (33.5 against 30.8 mm;
  // without it 30.0 against 35.0); over the benchmark's 45 quick rows the two were measured
  // together.
  auto solve = [&](double check) {
    return kagami::solve_motion(shot,
                                kagami::resolve_settings(shot, "default",
                                                         {{"track_key_check", check},
                                                          {"track_consistency_relative", 0},
                                                          {"background_pull", 0}}),
                                kagami::SolveOptions());
  };
  const kagami::Motion checked = solve(0.06), unchecked = solve(0);
  const int dropped = checked.report["tracks_dropped_at_keys"].get<int>();
  const double with_mm = mpjpe(shot, truth, checked), without_mm = mpjpe(shot, truth, unchecked);
  std::printf("occluder over a key: %d tracks dropped, %.2f mm (kept: %.2f mm)\n", dropped, with_mm,
              without_mm);
  EXPECT_EQ(unchecked.report["tracks_dropped_at_keys"].get<int>(), 0);
  EXPECT_GT(dropped, 0);
  // The links in view between two keys but hidden at both (none need be): a list, each entry
  // two keys, its links, a frame between them and a message.
  ASSERT_TRUE(checked.report["unseen_at_keys"].is_array());
  for (const auto& u : checked.report["unseen_at_keys"]) {
    EXPECT_LT(u["keys"][0].get<int>(), u["frame"].get<int>());
    EXPECT_LT(u["frame"].get<int>(), u["keys"][1].get<int>());
    EXPECT_FALSE(u["links"].empty());
    EXPECT_NE(u["message"].get<std::string>().find("hidden at both"), std::string::npos);
  }
  EXPECT_LT(with_mm, 0.95 * without_mm);  // 0.86 when last measured
  fs::remove_all(dir);
}

TEST(Solver, FastStepsKeepTheirTracksOnTheTinyRenderedClip) {
  // The forward and backward flows of a fast step disagree by more than a slow one's (a plain
  // limb's flow is set by its edges): with the tolerance growing with the step, more of the
  // tracks from the keys go on. (The benchmark measures what that does to the error.)
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  auto solve = [&](double relative) {
    return kagami::solve_motion(
        shot, kagami::resolve_settings(shot, "default", {{"track_consistency_relative", relative}}),
        kagami::SolveOptions());
  };
  const kagami::Motion grown = solve(0.4), fixed = solve(0);
  const long grown_targets = grown.report["track_targets"].get<long>(),
             fixed_targets = fixed.report["track_targets"].get<long>();
  std::printf("tiny: %ld track targets, %.2f mm (a fixed 0.5 px tolerance: %ld, %.2f mm)\n",
              grown_targets, mpjpe(shot, truth, grown), fixed_targets, mpjpe(shot, truth, fixed));
  EXPECT_GT(grown_targets, 1.05 * fixed_targets);  // 1.11 when last measured
}

TEST(Solver, AMocapStyleBodyWithHingesAndFixedLinksIsSolved) {
  // Nothing in the solver knows the default rig: 22 links with other names, eight levels,
  // hinge knees and elbows, fixed hands and toes, keys every 20 frames.
  const fs::path dir =
      fs::temp_directory_path() / ("kagami-test-mocap-body-" + std::to_string(::getpid()));
  const kagami::Model body = kagami::testing::mocap_style_body();
  ASSERT_EQ(body.size(), 22);
  ASSERT_EQ(body.max_level(), 7);
  const std::string path = kagami::testing::write_synthetic_clip(
      dir.string(), 41, 240, 180, 20, {}, body,
      [](const kagami::Model& m, int f) { return kagami::testing::mocap_style_pose(m, f); });
  const kagami::Shot shot = kagami::load_shot(path);
  const kagami::Motion truth = kagami::read_motion(dir.string() + "/truth.json", shot.body);
  const Solved s = solve_both(shot, truth, "default");
  std::printf("mocap-style body: baseline %.2f mm, solved %.2f mm in %.2f s\n", s.baseline_mm,
              s.solved_mm, s.solved.report["seconds"].get<double>());
  EXPECT_LT(s.solved_mm, 0.7 * s.baseline_mm);  // 0.57 when last measured
  // Hinges stay hinges and fixed links stay fixed in every solved frame.
  for (const auto& f : s.solved.frames) {
    for (int l = 0; l < shot.body.size(); ++l) {
      const kagami::Link& link = shot.body.links[l];
      const Eigen::Quaterniond& q = f.pose.rotations[l];
      if (link.joint == kagami::JointType::Fixed) {
        EXPECT_GT(std::abs(q.w()), 1 - 1e-9) << link.name << " " << f.frame;
      } else if (link.joint == kagami::JointType::Hinge) {
        EXPECT_LT((q.vec() - q.vec().dot(link.axis) * link.axis).norm(), 1e-9)
            << link.name << " " << f.frame;
      }
    }
  }
  fs::remove_all(dir);
}

TEST(Solver, SilhouetteTermFindsUncoveredForegroundOnTheTinyClip) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(kTiny + "/truth.json", shot.body);
  const kagami::SolverSettings settings =
      kagami::resolve_settings(shot, "default", nlohmann::json{{"silhouette", 2e-6}});
  const kagami::Motion solved = kagami::solve_motion(shot, settings, kagami::SolveOptions());
  size_t pixels = 0;
  for (const auto& level : solved.report["levels"])
    pixels += level["residuals"].value("silhouette", size_t{0});  // none in the joint refinement
  // The keyframe spline leaves some of the person uncovered between keys.
  EXPECT_GT(pixels, 100u);
  kagami::SolveOptions interpolate;
  interpolate.interpolate_only = true;
  const double baseline = mpjpe(shot, truth, kagami::solve_motion(shot, settings, interpolate));
  const double with_silhouette = mpjpe(shot, truth, solved);
  std::printf("tiny with silhouette: baseline %.2f mm, solved %.2f mm, %zu uncovered pixels\n",
              baseline, with_silhouette, pixels);
  EXPECT_LT(with_silhouette, 0.8 * baseline);
}

TEST(Solver, BackgroundPullBringsAnArmOffTheBackgroundBackOntoThePerson) {
  // Between two keys 20 frames apart with the left arm down, the arm rises out to the side and
  // comes down again (the rest of the body stands still); the arm is plain, and with no tracks
  // or flow the level pass's brightness terms have little to hold on to there. Where the solve
  // leaves the model's arm over the background, the pull draws it onto the arm the footage
  // shows.
  const fs::path dir =
      fs::temp_directory_path() / ("kagami-test-background-pull-" + std::to_string(::getpid()));
  auto motion = [](const kagami::Model& m, int f) {
    kagami::Pose pose = kagami::testing::synthetic_pose(m, 1);
    const double raise = 0.5 * std::pow(std::sin(M_PI * (f - 1) / 20.0), 2);
    const int arm = m.find("upperarm_l");
    pose.rotations[arm] =
        kagami::testing::axis_rotation(Eigen::Vector3d::UnitY(), -raise) * pose.rotations[arm];
    return pose;
  };
  const std::string path = kagami::testing::write_synthetic_clip(
      dir.string(), 21, 240, 180, 20, {}, kagami::default_body(), motion, 10, nullptr,
      {"upperarm_l", "forearm_l", "hand_l"});
  const kagami::Shot shot = kagami::load_shot(path);
  const kagami::Motion truth = kagami::read_motion(dir.string() + "/truth.json", shot.body);
  const int hand = shot.body.find("hand_l");
  auto hand_error_mm = [&](const kagami::Motion& m) {
    return kagami::score_motion(shot.body, shot.camera, key_frames(shot), truth, m)
        .links[hand]
        .mpjpe_mm;
  };
  auto solve = [&](double pull) {
    return kagami::solve_motion(
        shot,
        kagami::resolve_settings(shot, "default",
                                 {{"background_pull", pull}, {"tracks", 0}, {"flow", 0}}),
        kagami::SolveOptions());
  };
  const kagami::Motion pulled = solve(kagami::SolverSettings().background_pull),
                       unpulled = solve(0);
  const auto& joint = pulled.report["levels"].back();
  ASSERT_TRUE(joint.value("joint", false));
  EXPECT_GT(joint["residuals"]["background_pull"].get<int>(), 0);
  EXPECT_LT(joint["final"]["background_pull"].get<double>(),
            joint["initial"]["background_pull"].get<double>());
  kagami::SolveOptions interpolate;
  interpolate.interpolate_only = true;
  const double spline_mm = hand_error_mm(
      kagami::solve_motion(shot, kagami::resolve_settings(shot, "default"), interpolate));
  const double pulled_mm = hand_error_mm(pulled), unpulled_mm = hand_error_mm(unpulled);
  std::printf(
      "plain left arm raised between keys, hand: keyframe spline %.1f mm, solved %.1f mm, "
      "with the pull %.1f mm\n",
      spline_mm, unpulled_mm, pulled_mm);
  EXPECT_LT(pulled_mm, 0.8 * unpulled_mm);  // 0.68 when last measured (135.4 -> 91.5 mm)
  fs::remove_all(dir);
}

TEST(Solver, CancelStopsWithinASecond) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  kagami::SolverSettings settings = kagami::resolve_settings(shot, "default");
  settings.sweeps = 5;
  settings.max_iterations = 100;
  std::atomic<bool> cancel{false};
  kagami::SolveOptions options;
  options.cancel = &cancel;
  std::chrono::steady_clock::time_point asked;
  int calls = 0;
  options.progress = [&](const kagami::SolveProgress& p) {
    if (p.stage == "solve" && ++calls == 5) {
      asked = std::chrono::steady_clock::now();
      cancel = true;
    }
  };
  EXPECT_THROW(kagami::solve_motion(shot, settings, options), kagami::Cancelled);
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - asked).count();
  EXPECT_GE(calls, 5);
#if defined(__SANITIZE_ADDRESS__)
  EXPECT_LT(took, 5.0);  // the sanitized build (KAGAMI_SANITIZE) runs several times slower
#else
  EXPECT_LT(took, 1.0);
#endif
}

TEST(Solver, InterpolateOnlyIsTheKeyframeSpline) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "/shot.json");
  kagami::SolveOptions options;
  options.interpolate_only = true;
  const kagami::SolverSettings settings = kagami::resolve_settings(shot, "");
  const kagami::Motion m = kagami::solve_motion(shot, settings, options);
  const kagami::MotionSpline spline =
      kagami::make_keyframe_spline(shot.body, shot.keyframes, settings.tangents);
  ASSERT_EQ(m.frames.size(), 24u);
  for (const auto& f : m.frames) {
    const kagami::Pose p = spline.evaluate(shot.body, f.frame);
    EXPECT_LT((p.root_position - f.pose.root_position).norm(), 1e-12);
  }
}

}  // namespace
