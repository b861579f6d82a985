// The solver's landmark term on the tiny sample: it runs the pass once, writes the file the
// options name, reuses it while fresh, and its report says what the landmarks gave; and with
// landmarks where the true joints are, it brings the solve between far-apart keys nearer the truth.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "kagami/atomic_file.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"
#include "kagami/pose.hpp"
#include "kagami/shot.hpp"
#include "kagami/solver.hpp"
#include "solve/landmark_targets.hpp"

namespace fs = std::filesystem;

namespace {

#ifdef KAGAMI_NO_LANDMARK_MODELS
#define SKIP_WITHOUT_MODELS() GTEST_SKIP() << "built without the landmark models"
#else
#define SKIP_WITHOUT_MODELS()
#endif

TEST(LandmarkTerm, MakesTheLandmarksOnceAndReportsThem) {
  SKIP_WITHOUT_MODELS();
  const kagami::Shot shot = kagami::load_shot(std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny/shot.json");
  const kagami::SolverSettings s = kagami::resolve_settings(
      shot, "", {{"landmarks", 3e-4}, {"max_iterations", 0}, {"joint_iterations", 2}});
  const fs::path dir = fs::temp_directory_path() / "kagami_landmark_term";
  fs::remove_all(dir);
  kagami::SolveOptions options;
  options.landmarks_path = (dir / "tiny.landmarks.json").string();
  const kagami::Motion first = kagami::solve_motion(shot, s, options);
  ASSERT_TRUE(fs::exists(options.landmarks_path));
  const nlohmann::json& rep = first.report.at("landmarks");
  EXPECT_TRUE(rep.at("made").get<bool>());
  EXPECT_EQ(rep.at("frames_used").get<int>(), shot.frame_end - shot.frame_begin + 1);
  EXPECT_GT(rep.at("key_offsets").get<int>(), 0);
  EXPECT_TRUE(rep.at("unbound").empty());
  ASSERT_EQ(rep.at("per_frame_px").size(), static_cast<size_t>(shot.frame_end - shot.frame_begin + 1));
  EXPECT_LT(rep.at("per_frame_px").at(5).get<double>(), 15.0);
  bool has_term = false;
  for (const auto& level : first.report.at("levels"))
    if (level.at("residuals").contains("landmarks") && level.at("residuals").at("landmarks").get<int>() > 0)
      has_term = true;
  EXPECT_TRUE(has_term);
  const kagami::Motion second = kagami::solve_motion(shot, s, options);
  EXPECT_FALSE(second.report.at("landmarks").at("made").get<bool>());
  // Off, the solve has no landmarks block and reads no file.
  const kagami::Motion off = kagami::solve_motion(shot, kagami::resolve_settings(shot, "", {{"max_iterations", 0}, {"joint_iterations", 2}}), options);
  EXPECT_FALSE(off.report.contains("landmarks"));
  fs::remove_all(dir);
}

// The term itself, apart from the network's error: the tiny sample keyed from its truth every 20
// frames (1, 21, 24), with every landmark the default body binds placed where the true pose puts
// its rig point. Measured: 27.6 mm off, 9.7 mm with the term.
TEST(LandmarkTerm, LandmarksOnTheTrueJointsBringTheSolveNearerTheTruth) {
  SKIP_WITHOUT_MODELS();
  const std::string sample = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";
  const kagami::Shot given = kagami::load_shot(sample + "/shot.json");
  const kagami::Motion truth = kagami::read_motion(sample + "/truth.json", given.body);
  const fs::path dir = fs::temp_directory_path() / "kagami_landmark_term_truth";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const nlohmann::json doc = kagami::shot_keyed_from_truth(given, truth, 20);
  std::set<int> key_frames;
  for (const auto& key : doc.at("keyframes")) key_frames.insert(key.at("frame").get<int>());
  const std::string shot_path = (dir / "shot.json").string();
  kagami::write_json_atomically(shot_path, doc);
  const kagami::Shot shot = kagami::load_shot(shot_path);
  ASSERT_EQ(key_frames.size(), 3u);

  kagami::Landmarks lm;
  const kagami::LandmarkModels models = kagami::find_landmark_models("", "full");
  lm.footage = kagami::footage_identity(shot);
  lm.model = kagami::model_identity(models.landmark);
  lm.detector = kagami::model_identity(models.detector);
  lm.frame_begin = shot.frame_begin;
  lm.frame_end = shot.frame_end;
  const std::vector<kagami::LandmarkBinding> bindings = kagami::bind_landmarks(shot.body, nullptr);
  ASSERT_GE(bindings.size(), 20u);
  for (int f = shot.frame_begin; f <= shot.frame_end; ++f) {
    kagami::Kinematics k;
    kagami::forward_kinematics(shot.body, truth.find(f)->pose, k);
    kagami::LandmarkFrame frame;
    frame.frame = f;
    frame.score = 1;
    frame.source = kagami::CropSource::Keys;
    frame.crop.size = 100;
    frame.points.resize(kagami::kLandmarkCount);
    for (const kagami::LandmarkBinding& b : bindings) {
      const Eigen::Vector3d x = k.joint[b.link] + k.rotation[b.link] * b.base;
      double u = 0, v = 0;
      ASSERT_TRUE(shot.camera.project(x, &u, &v));
      kagami::Landmark& p = frame.points[b.landmark];
      p.image = Eigen::Vector3d(u, v, 0);
      p.visibility = p.presence = 1;
    }
    lm.frames.push_back(frame);
  }
  kagami::SolveOptions options;
  options.landmarks_path = (dir / "true.landmarks.json").string();
  kagami::write_landmarks(options.landmarks_path, lm);

  const kagami::Motion off = kagami::solve_motion(shot, kagami::resolve_settings(shot, "", {}), options);
  // The term as such: every bound landmark, no smoothing, gating or dead zone.
  const kagami::Motion on = kagami::solve_motion(
      shot,
      kagami::resolve_settings(shot, "",
                               {{"landmarks", 1e-3}, {"landmark_min_visibility", 0.5},
                                {"landmark_dead_zone", 0.0}, {"landmark_track_cover", 0.0},
                                {"landmark_smooth_frames", 0}, {"landmark_limbs_only", false},
                                {"landmark_offset_frames", 0}}),
      options);
  EXPECT_FALSE(on.report.at("landmarks").at("made").get<bool>());  // the file above, not the network
  const double e_off = kagami::score_motion(shot.body, shot.camera, key_frames, truth, off).mpjpe_mm;
  const double e_on = kagami::score_motion(shot.body, shot.camera, key_frames, truth, on).mpjpe_mm;
  EXPECT_LT(e_on, 0.6 * e_off) << "off " << e_off << " mm, on " << e_on << " mm";
  fs::remove_all(dir);
}

}  // namespace
