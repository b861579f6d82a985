// The solver's landmark term on the tiny sample: it runs the pass once, writes the file the
// options name, reuses it while fresh, and its report says what the landmarks gave.
#include <gtest/gtest.h>

#include <filesystem>

#include "kagami/shot.hpp"
#include "kagami/solver.hpp"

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

}  // namespace
