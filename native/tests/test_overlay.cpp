// kagami-overlay as a process on the tiny sample: the video and, with --png-dir, every frame as a
// PNG in a folder it creates; a folder it cannot create is one message and a non-zero exit.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "test_process.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";
const std::string kBuild = KAGAMI_BUILD_DIR;

class OverlayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = kagami_test::per_test_dir("kagami-test-overlay-");
    motion_ = (dir_ / "motion.json").string();
    ASSERT_EQ(run(kBuild + "/kagami-solve '" + kTiny + "/shot.json' -o '" + motion_ +
                  "' --interpolate-only"),
              0)
        << err_;
  }
  void TearDown() override { fs::remove_all(dir_); }

  int run(const std::string& command) {
    return kagami_test::run_command(command, (dir_ / "stderr.txt").string(), &err_);
  }
  int overlay(const std::string& png_dir) {
    return run(kBuild + "/kagami-overlay '" + kTiny + "/shot.json' '" + motion_ + "' -o '" +
               (dir_ / "overlay.mp4").string() + "' --png-dir '" + png_dir + "'");
  }

  fs::path dir_;
  std::string motion_, err_;
};

TEST_F(OverlayTest, WritesEveryFrameIntoAFolderItCreates) {
  const fs::path pngs = dir_ / "new" / "frames";
  ASSERT_EQ(overlay(pngs.string()), 0) << err_;
  EXPECT_TRUE(fs::exists(dir_ / "overlay.mp4"));
  int count = 0;
  for (const auto& entry : fs::directory_iterator(pngs))
    count += entry.path().extension() == ".png";
  EXPECT_EQ(count, 24);  // the tiny sample's frames 1-24
  EXPECT_TRUE(fs::exists(pngs / "frame_0001.png"));
  EXPECT_TRUE(fs::exists(pngs / "frame_0024.png"));
}

TEST_F(OverlayTest, AFolderThatCannotBeMadeIsOneMessage) {
  std::ofstream((dir_ / "a_file").string()) << "not a folder";
  const std::string pngs = (dir_ / "a_file" / "frames").string();
  EXPECT_NE(overlay(pngs), 0);
  EXPECT_NE(err_.find(pngs), std::string::npos) << err_;
  EXPECT_EQ(err_.find('\n'), err_.size() - 1) << err_;
  EXPECT_FALSE(fs::exists(dir_ / "overlay.mp4"));
}

}  // namespace
