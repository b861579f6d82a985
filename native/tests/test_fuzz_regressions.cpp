// What fuzzing the readers found (tools/fuzz.sh), kept: each input of native/tests/data/fuzz/
// TARGET/NAME.json goes through the reader its fuzz target drives and must be refused with the
// project's own error, whose message holds the text of NAME.expect. Deep nesting is made here.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "kagami/body.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kData = fs::path(KAGAMI_SOURCE_DIR) / "native/tests/data/fuzz";
const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string s((std::istreambuf_iterator<char>(in)), {});
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

// The folder the shot fuzz target runs in: image sequences of the samples' sizes it may name.
fs::path shot_folder() {
  const fs::path dir = kagami_test::per_test_dir("kagami-test-fuzz-");
  for (const cv::Size size : {cv::Size(320, 240), cv::Size(640, 480)}) {
    const fs::path seq =
        dir / ("seq" + std::to_string(size.width) + "x" + std::to_string(size.height));
    fs::create_directories(seq);
    cv::imwrite((seq / "0001.pgm").string(), cv::Mat(size, CV_8U, cv::Scalar(128)));
    for (int n = 2; n <= 100; ++n) {
      char name[16];
      std::snprintf(name, sizeof name, "%04d.pgm", n);
      fs::create_symlink("0001.pgm", seq / name);
    }
  }
  return dir;
}

// The message the target's reader refuses `input` with; "" when it reads. Any other exception
// escapes and fails the test, as it crashes the fuzz target.
std::string refusal(const std::string& target, const fs::path& input, const fs::path& folder) {
  try {
    if (target == "shot") {
      const fs::path shot = folder / "shot.json";
      fs::copy_file(input, shot, fs::copy_options::overwrite_existing);
      const kagami::Shot s = kagami::load_shot(shot.string());
      kagami::resolve_settings(s, "");
    } else if (target == "motion") {
      const kagami::Model body =
          kagami::body_from_json(kagami::read_json_file(kTiny + "/shot.json")["body"]);
      kagami::read_motion(input.string(), body);
    } else {
      kagami::body_from_json(kagami::read_json_file(input.string()));
    }
  } catch (const kagami::ShotError& e) {
    return e.what();
  } catch (const kagami::MotionError& e) {
    return e.what();
  } catch (const kagami::BodyError& e) {
    return e.what();
  }
  return "";
}

TEST(FuzzRegression, StoredInputsAreRefusedClearly) {
  const fs::path folder = shot_folder();
  int tried = 0;
  for (const std::string target : {"shot", "motion", "body"}) {
    if (!fs::exists(kData / target)) continue;
    for (const auto& entry : fs::directory_iterator(kData / target)) {
      if (entry.path().extension() != ".json") continue;
      const fs::path expect = fs::path(entry.path()).replace_extension(".expect");
      ASSERT_TRUE(fs::exists(expect)) << expect;
      const std::string message = refusal(target, entry.path(), folder);
      EXPECT_NE(message, "") << entry.path() << " was read";
      EXPECT_NE(message.find(read_text(expect)), std::string::npos)
          << entry.path() << ": " << message;
      ++tried;
    }
  }
  EXPECT_GT(tried, 0);
  fs::remove_all(folder);
}

TEST(FuzzRegression, DeepNestingIsRefusedBeforeItOverflowsTheStack) {
  const fs::path dir = kagami_test::per_test_dir("kagami-test-fuzz-");
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  // As a whole file, and as the value of a field (the shot's solver block, a motion's report).
  std::string shot = read_text(kTiny + "/shot.json");
  shot.insert(shot.find('{') + 1, "\"solver\": " + deep + ",");
  std::ofstream(dir / "shot.json") << shot;
  std::ofstream(dir / "deep.json") << deep;
  std::ofstream(dir / "motion.json")
      << "{\"format\": \"kagami-motion/1\", \"report\": " + deep + ", \"frames\": []}";
  const std::string nested = "nested deeper than 100 levels";
  try {
    kagami::load_shot((dir / "shot.json").string());
    FAIL() << "a 200,000-deep solver block loaded";
  } catch (const kagami::ShotError& e) {
    EXPECT_EQ(std::string(e.what()).find((dir / "shot.json").string() + ": " + nested), 0u)
        << e.what();
  }
  for (const char* name : {"deep.json", "motion.json"}) {
    try {
      kagami::read_json_file((dir / name).string());
      FAIL() << name << " was read";
    } catch (const kagami::MotionError& e) {
      EXPECT_NE(std::string(e.what()).find(nested), std::string::npos) << e.what();
    }
  }
  // 100 levels are still read (a report may nest a few).
  std::ofstream(dir / "ok.json") << std::string(100, '[') + std::string(100, ']');
  EXPECT_NO_THROW(kagami::read_json_file((dir / "ok.json").string()));
  std::ofstream(dir / "over.json") << std::string(101, '[') + std::string(101, ']');
  EXPECT_THROW(kagami::read_json_file((dir / "over.json").string()), kagami::MotionError);
  fs::remove_all(dir);
}

}  // namespace
