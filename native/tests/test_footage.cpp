// Footage decoding: image-sequence patterns, grey float values, pyramids, video range checks
// and cancellation.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "kagami/footage.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTinyVideo = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny/footage.mp4";

TEST(Footage, SequencePatterns) {
  EXPECT_TRUE(kagami::is_image_sequence("frames/%04d.png"));
  EXPECT_TRUE(kagami::is_image_sequence("frames/####.png"));
  EXPECT_TRUE(kagami::is_image_sequence("img%d.jpg"));
  EXPECT_FALSE(kagami::is_image_sequence("footage.mp4"));
  EXPECT_EQ(kagami::sequence_file("frames/%04d.png", 7), "frames/0007.png");
  EXPECT_EQ(kagami::sequence_file("frames/####.png", 12), "frames/0012.png");
  EXPECT_EQ(kagami::sequence_file("img%d.jpg", 123), "img123.jpg");
}

TEST(Footage, ImageSequenceIsReadAsGreyFloatWithPyramid) {
  const fs::path dir =
      fs::temp_directory_path() / ("kagami-test-footage-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Frames 1..5 numbered from 1: frame f has value 40 f everywhere, with a bright pixel.
  for (int f = 1; f <= 5; ++f) {
    cv::Mat img(48, 64, CV_8UC3, cv::Scalar(40 * f, 40 * f, 40 * f));
    img.at<cv::Vec3b>(10, 20) = cv::Vec3b(255, 255, 255);
    char name[32];
    std::snprintf(name, sizeof name, "%04d.png", f);
    cv::imwrite((dir / name).string(), img);
  }
  const std::string pattern = (dir / "%04d.png").string();
  const kagami::FootageInfo info = kagami::probe_footage(pattern, 1, "shot.json: footage");
  EXPECT_TRUE(info.image_sequence);
  EXPECT_EQ(info.width, 64);
  EXPECT_EQ(info.height, 48);
  EXPECT_EQ(info.image_count, 5);

  const kagami::Footage footage = kagami::read_footage(pattern, 1, 2, 4, 2);
  ASSERT_EQ(footage.frame_count(), 3);
  ASSERT_EQ(footage.levels.size(), 3u);
  EXPECT_EQ(footage.image(0, 3).type(), CV_32F);
  EXPECT_NEAR(footage.image(0, 3).at<float>(0, 0), 120 / 255.0, 1e-6);
  EXPECT_NEAR(footage.image(0, 2).at<float>(10, 20), 1.0, 1e-6);
  EXPECT_EQ(footage.image(1, 3).cols, 32);
  EXPECT_EQ(footage.image(2, 3).rows, 12);
  EXPECT_NEAR(footage.image(2, 4).at<float>(5, 5), 160 / 255.0, 1e-5);

  // Colour kept at one pyramid level on request (BGR, 0-1).
  EXPECT_TRUE(footage.colour.empty());
  const kagami::Footage coloured = kagami::read_footage(pattern, 1, 2, 4, 1, nullptr, {}, 1);
  ASSERT_EQ(coloured.colour.size(), 3u);
  EXPECT_EQ(coloured.colour_level, 1);
  EXPECT_EQ(coloured.colour[1].type(), CV_32FC3);
  EXPECT_EQ(coloured.colour[1].cols, 32);
  EXPECT_NEAR(coloured.colour[1].at<cv::Vec3f>(20, 25)[2], 120 / 255.0, 1e-5);

  // A sequence numbered from 0 with first_frame 1: image 0 is frame 1.
  EXPECT_THROW(kagami::read_footage(pattern, 1, 4, 6, 0), kagami::FootageError);
  std::atomic<bool> cancel{true};
  EXPECT_THROW(kagami::read_footage(pattern, 1, 1, 5, 0, &cancel), kagami::Cancelled);
  fs::remove_all(dir);
}

TEST(Footage, VideoIsDecodedAndItsEndChecked) {
  const kagami::FootageInfo info = kagami::probe_footage(kTinyVideo, 1, "shot.json: footage");
  EXPECT_FALSE(info.image_sequence);
  EXPECT_EQ(info.width, 320);
  EXPECT_EQ(info.height, 240);
  EXPECT_EQ(info.image_count, 24);
  const kagami::Footage footage = kagami::read_footage(kTinyVideo, 1, 20, 24, 1);
  EXPECT_EQ(footage.frame_count(), 5);
  EXPECT_EQ(footage.width, 320);
  double mean = cv::mean(footage.image(0, 22))[0];
  EXPECT_GT(mean, 0.05);
  EXPECT_LT(mean, 0.95);
  try {
    kagami::read_footage(kTinyVideo, 1, 20, 30, 0);
    FAIL() << "decoding past the end of the video did not fail";
  } catch (const kagami::FootageError& e) {
    EXPECT_NE(std::string(e.what()).find("ends after 24 images"), std::string::npos) << e.what();
  }
}

TEST(Footage, MissingFilesAreNamed) {
  try {
    kagami::probe_footage("/no/such/file.mp4", 1, "shot.json: footage");
    FAIL();
  } catch (const kagami::FootageError& e) {
    EXPECT_EQ(std::string(e.what()), "shot.json: footage: '/no/such/file.mp4' does not exist");
  }
}

}  // namespace
