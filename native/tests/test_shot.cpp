// Shot loading: every bad-shot case gives one clear line naming the file and the field, from
// load_shot and from kagami-solve (non-zero exit); a good shot loads with its settings.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";

class ShotFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = kagami_test::per_test_dir("kagami-test-shot-");
    base_ = kagami::read_json_file(kTiny + "/shot.json");
    base_["footage"] = kTiny + "/footage.mp4";
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const json& shot, const std::string& name = "shot.json") {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << shot.dump(1);
    return path;
  }
  std::string write_text(const std::string& text) {
    const std::string path = (dir_ / "shot.json").string();
    std::ofstream(path) << text;
    return path;
  }
  // The load_shot message (empty when the shot loads).
  static std::string load_error(const std::string& path) {
    try {
      kagami::load_shot(path);
    } catch (const kagami::ShotError& e) {
      return e.what();
    }
    return "";
  }
  // Runs kagami-solve; returns its exit status and fills its stderr.
  int run_cli(const std::string& shot, std::string* err) const {
    return kagami_test::run_command(std::string(KAGAMI_BUILD_DIR) + "/kagami-solve '" + shot +
                                        "' -o '" + (dir_ / "motion.json").string() +
                                        "' --interpolate-only",
                                    (dir_ / "stderr.txt").string(), err);
  }
  // Both ways: load_shot's message and the CLI's single stderr line hold every `needle`.
  void expect_rejected(const std::string& path, const std::vector<std::string>& needles) {
    const std::string message = load_error(path);
    ASSERT_FALSE(message.empty()) << "the bad shot loaded: " << path;
    EXPECT_NE(message.find(path), std::string::npos) << message;
    for (const auto& n : needles) EXPECT_NE(message.find(n), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    std::string err;
    EXPECT_NE(run_cli(path, &err), 0);
    EXPECT_EQ(err, message + "\n");
    EXPECT_FALSE(fs::exists(dir_ / "motion.json"));
  }

  fs::path dir_;
  json base_;
};

TEST_F(ShotFileTest, TheTinySampleLoads) {
  const kagami::Shot shot = kagami::load_shot(write(base_));
  EXPECT_EQ(shot.frame_begin, 1);
  EXPECT_EQ(shot.frame_end, 24);
  EXPECT_EQ(shot.keyframes.size(), 4u);
  EXPECT_EQ(shot.body.size(), 17);
  EXPECT_EQ(kagami::resolve_settings(shot, "").mode, "default");
  std::string err;
  EXPECT_EQ(run_cli(write(base_), &err), 0) << err;
  EXPECT_TRUE(fs::exists(dir_ / "motion.json"));
}

TEST_F(ShotFileTest, MissingFootage) {
  base_["footage"] = "no_such_video.mp4";
  expect_rejected(write(base_), {"footage", "no_such_video.mp4", "does not exist"});
}

TEST_F(ShotFileTest, UnreadableFootage) {
  std::ofstream((dir_ / "broken.mp4").string()) << "this is not a video";
  base_["footage"] = "broken.mp4";
  expect_rejected(write(base_), {"footage", "broken.mp4", "not a video"});
}

TEST_F(ShotFileTest, MissingImageSequence) {
  base_["footage"] = "frames/%04d.png";
  expect_rejected(write(base_), {"footage", "no image of the sequence"});
}

TEST_F(ShotFileTest, FrameRangePastTheFootage) {
  base_["frames"] = {1, 400};
  expect_rejected(write(base_), {"frames", "runs past the footage", "[1, 24]"});
}

TEST_F(ShotFileTest, FrameRangeBeforeTheFootage) {
  base_["first_frame"] = 5;
  expect_rejected(write(base_), {"frames", "before the footage's first frame 5"});
}

TEST_F(ShotFileTest, KeyframeOutsideTheRange) {
  base_["frames"] = {1, 20};
  expect_rejected(write(base_), {"keyframes[3].frame", "24 is outside frames [1, 20]"});
}

TEST_F(ShotFileTest, KeyframeNamingAnUnknownLink) {
  base_["keyframes"][1]["rotations"]["tail"] = {1, 0, 0, 0};
  expect_rejected(write(base_), {"keyframes[1].rotations.tail", "names no link"});
}

TEST_F(ShotFileTest, NonUnitQuaternion) {
  base_["keyframes"][2]["rotations"]["shin_l"] = {1, 0.5, 0, 0};
  expect_rejected(write(base_), {"keyframes[2].rotations.shin_l", "unit length"});
}

TEST_F(ShotFileTest, NaNQuaternion) {
  // Python's json.dump writes NaN as a bare word.
  base_["keyframes"][0]["root_rotation"] = {12345.5, 0, 0, 0};
  std::string text = base_.dump(1);
  const size_t at = text.find("12345.5");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 7, "NaN");
  expect_rejected(write_text(text), {"keyframes[0].root_rotation[0]", "NaN"});
}

TEST_F(ShotFileTest, FewerThanTwoKeyframes) {
  base_["keyframes"] = json::array({base_["keyframes"][0]});
  expect_rejected(write(base_), {"keyframes", "at least two keyframes"});
}

TEST_F(ShotFileTest, NonPositiveFocalLength) {
  base_["camera"]["fx"] = 0;
  expect_rejected(write(base_), {"camera.fx", "focal length must be positive"});
}

TEST_F(ShotFileTest, BodyEntirelyBehindTheCamera) {
  // Turn the camera round: it now looks away from the person.
  auto& m = base_["camera"]["world_to_camera"];
  for (int r = 0; r < 3; r += 2) {
    for (int c = 0; c < 4; ++c) m[r][c] = -m[r][c].get<double>();
  }
  expect_rejected(write(base_), {"keyframes[0]", "entirely behind the camera"});
}

TEST_F(ShotFileTest, UnknownSolverKey) {
  base_["solver"] = {{"alpah", 1e-6}};
  expect_rejected(write(base_), {"solver.alpah", "unknown setting"});
}

TEST_F(ShotFileTest, BadSolverValue) {
  base_["solver"] = {{"sweeps", 0}};
  expect_rejected(write(base_), {"solver.sweeps", "whole number in [1, 20]"});
}

TEST_F(ShotFileTest, LevelPassTermWithoutTheLevelPass) {
  base_["solver"] = {{"silhouette", 2e-6}, {"max_iterations", 0}};
  expect_rejected(write(base_), {"solver.silhouette", "max_iterations"});
  base_["solver"] = {{"foreground", 1.0}, {"max_iterations", 0}};
  expect_rejected(write(base_), {"solver.foreground", "max_iterations"});
  base_["solver"] = {{"silhouette", 2e-6}};  // the default has a level-by-level pass
  EXPECT_NO_THROW(kagami::load_shot(write(base_)));
  // Where the override (--set, Python's settings=) brings the conflict, the message names it,
  // not the file's block.
  const kagami::Shot shot = kagami::load_shot(write(base_));
  for (const json& overrides :
       {json{{"max_iterations", 0}},
        json{{"silhouette", 0}, {"foreground", 1.0}, {"max_iterations", 0}}}) {
    try {
      kagami::resolve_settings(shot, "", overrides);
      ADD_FAILURE() << "accepted " << overrides.dump();
    } catch (const kagami::ShotError& e) {
      const std::string message = e.what();
      EXPECT_EQ(message.rfind("settings.", 0), 0u) << message;
      EXPECT_NE(message.find("max_iterations"), std::string::npos) << message;
    }
  }
}

TEST_F(ShotFileTest, NotJson) {
  expect_rejected(write_text("{\"format\": \"kagami-shot/1\", "), {"not valid JSON"});
}

TEST_F(ShotFileTest, WrongFormat) {
  base_["format"] = "kagami-shot/2";
  expect_rejected(write(base_), {"format", "kagami-shot/1"});
}

TEST(SolverSettings, ModesAndOverrides) {
  const kagami::SolverSettings paper = kagami::settings_for_mode("paper");
  EXPECT_EQ(paper.knot_spacing, 0);
  EXPECT_EQ(paper.anchor, 0);
  EXPECT_EQ(paper.sweeps, 1);
  EXPECT_EQ(paper.tangents, kagami::TangentRule::Paper);
  kagami::SolverSettings s = paper;
  kagami::apply_solver_block(s, {{"alpha", 2e-6}, {"pyramid", {2, 1}}}, "solver");
  EXPECT_DOUBLE_EQ(s.alpha, 2e-6);
  EXPECT_EQ(s.pyramid, (std::vector<int>{2, 1}));
  EXPECT_EQ(s.mode, "paper");
  EXPECT_THROW(kagami::apply_solver_block(s, {{"pyramid", {1, 2}}}, "solver"), kagami::ShotError);
  EXPECT_THROW(kagami::settings_for_mode("fast"), kagami::ShotError);
  // Free knots every 0.15 s of footage unless given in frames.
  const kagami::SolverSettings d = kagami::settings_for_mode("default");
  EXPECT_EQ(kagami::knot_spacing_frames(d, 30), 5);
  EXPECT_EQ(kagami::knot_spacing_frames(d, 15), 2);
  EXPECT_EQ(kagami::knot_spacing_frames(d, 24), 4);
  EXPECT_EQ(kagami::knot_spacing_frames(d, 60), 9);
  EXPECT_EQ(kagami::knot_spacing_frames(d, 5), 2);
  EXPECT_EQ(kagami::knot_spacing_frames(paper, 60), 0);
  kagami::SolverSettings k = d;
  kagami::apply_solver_block(k, {{"knot_spacing", 3}}, "solver");
  EXPECT_EQ(kagami::knot_spacing_frames(k, 60), 3);
  kagami::apply_solver_block(k, {{"knot_spacing", "auto"}}, "solver");
  EXPECT_EQ(kagami::knot_spacing_frames(k, 60), 9);
  EXPECT_EQ(kagami::settings_to_json(k)["knot_spacing"], "auto");
  for (const nlohmann::json& bad : {nlohmann::json(1), nlohmann::json("often"), nlohmann::json(-2)})
    EXPECT_THROW(kagami::apply_solver_block(k, {{"knot_spacing", bad}}, "solver"),
                 kagami::ShotError)
        << bad;
  // The tracks' DIS scale: "auto" by default (chosen from the person's height), or a number.
  EXPECT_EQ(kagami::settings_to_json(d)["track_finest_scale"], "auto");
  kagami::apply_solver_block(k, {{"track_finest_scale", 0}}, "solver");
  EXPECT_EQ(kagami::settings_to_json(k)["track_finest_scale"], 0);
  kagami::apply_solver_block(k, {{"track_finest_scale", "auto"}}, "solver");
  EXPECT_EQ(k.track_finest_scale, -1);
  for (const nlohmann::json& bad : {nlohmann::json("fine"), nlohmann::json(-1), nlohmann::json(5)})
    EXPECT_THROW(kagami::apply_solver_block(k, {{"track_finest_scale", bad}}, "solver"),
                 kagami::ShotError)
        << bad;
  for (const char* key : {"track_key_check", "track_consistency_relative", "background_pull",
                          "background_pull_min", "background_pull_reach", "background_pull_share"})
    EXPECT_THROW(kagami::apply_solver_block(k, {{key, -0.1}}, "solver"), kagami::ShotError) << key;
  // The background pull: a share of the range in (0, 1]; on or off on the legs; off in paper mode.
  EXPECT_THROW(kagami::apply_solver_block(k, {{"background_pull_share", 1.5}}, "solver"),
               kagami::ShotError);
  EXPECT_THROW(kagami::apply_solver_block(k, {{"background_pull_legs", 1}}, "solver"),
               kagami::ShotError);
  EXPECT_GT(d.background_pull, 0);
  EXPECT_EQ(paper.background_pull, 0);
  // Every key settings_to_json writes is one apply_solver_block accepts.
  kagami::SolverSettings round = kagami::settings_for_mode("default");
  EXPECT_NO_THROW(kagami::apply_solver_block(round, kagami::settings_to_json(paper), "solver"));
  EXPECT_EQ(kagami::settings_to_json(round), kagami::settings_to_json(paper));
}

}  // namespace

// The optional floor: read, written back, and a bad one refused in one line.
TEST_F(ShotFileTest, TheFloorIsReadAndWrittenBack) {
  EXPECT_FALSE(kagami::load_shot(write(base_)).has_floor);
  base_["floor"] = {{"z", -0.02}};
  const kagami::Shot shot = kagami::load_shot(write(base_));
  EXPECT_TRUE(shot.has_floor);
  EXPECT_DOUBLE_EQ(shot.floor_z, -0.02);
  EXPECT_DOUBLE_EQ(kagami::shot_to_json(shot).at("floor").at("z").get<double>(), -0.02);
  std::string err;
  EXPECT_EQ(run_cli(write(base_), &err), 0) << err;
}

TEST_F(ShotFileTest, ABadFloorIsOneMessage) {
  base_["floor"] = 0.0;
  expect_rejected(write(base_), {"floor", "must be an object"});
  base_["floor"] = {{"z", "low"}};
  expect_rejected(write(base_), {"floor.z"});
  base_["floor"] = json::object();
  expect_rejected(write(base_), {"floor", "z"});
  base_["floor"] = {{"z", 1e9}};
  expect_rejected(write(base_), {"floor.z", "within 1000 m"});
}
