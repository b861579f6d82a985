// Footage decoding: image-sequence patterns, grey float values, pyramids, video range checks
// and cancellation.
#include <gtest/gtest.h>

#include <cstdlib>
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
  ASSERT_EQ(footage.max_level, 2);
  EXPECT_EQ(footage.image(0, 3).type(), CV_32F);
  EXPECT_NEAR(footage.image(0, 3).at<float>(0, 0), 120 / 255.0, 1e-6);
  EXPECT_NEAR(footage.image(0, 2).at<float>(10, 20), 1.0, 1e-6);
  EXPECT_EQ(footage.image(1, 3).cols, 32);
  EXPECT_EQ(footage.image(2, 3).rows, 12);
  EXPECT_NEAR(footage.image(2, 4).at<float>(5, 5), 160 / 255.0, 1e-5);

  // Colour kept at one pyramid level on request (BGR, 0-1).
  EXPECT_EQ(footage.colour_level, -1);
  const kagami::Footage coloured = kagami::read_footage(pattern, 1, 2, 4, 1, nullptr, {}, 1);
  EXPECT_EQ(coloured.colour_level, 1);
  const cv::Mat colour = coloured.colour_image(1, 3);
  EXPECT_EQ(colour.type(), CV_32FC3);
  EXPECT_EQ(colour.cols, 32);
  EXPECT_NEAR(colour.at<cv::Vec3f>(20, 25)[2], 120 / 255.0, 1e-5);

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

// The footage's bytes per frame are bounded: 8-bit footage is kept as 8-bit grey (a quarter of
// float) with its colour at the colour level, and above keep_bytes nothing is kept at all; a pass
// sees the same images either way, to the bit.
TEST(Footage, KeptImagesAreCompactAndDecodingAgainGivesTheSameImages) {
  const fs::path dir =
      fs::temp_directory_path() / ("kagami-test-footage-store-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string clip = (dir / "long.mp4").string();
  // 100 frames of the tiny sample, played four times over, re-encoded.
  const std::string cmd = "ffmpeg -v error -y -stream_loop 4 -i '" + kTinyVideo +
                          "' -frames:v 100 -c:v libx264 -pix_fmt yuv420p '" + clip + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const int w = 320, h = 240, frames = 100;
  const kagami::Footage kept = kagami::read_footage(clip, 1, 1, frames, 2, nullptr, {}, 1);
  ASSERT_EQ(kept.kept.size(), size_t(frames));
  // Grey 1 byte a pixel, colour 3 bytes a pixel at half size: 1.75 bytes a full-size pixel.
  const size_t bound = size_t(frames) * (w * h + 3 * (w / 2) * (h / 2));
  EXPECT_LE(kept.kept_bytes(), bound);
  EXPECT_GE(kept.kept_bytes(), bound * 9 / 10);
  const kagami::Footage streamed = kagami::read_footage(clip, 1, 1, frames, 2, nullptr, {}, 1, 0);
  EXPECT_TRUE(streamed.kept.empty());
  EXPECT_EQ(streamed.kept_bytes(), 0u);
  // Frames 40..60 in two calls of one reader, as the tracks read their stretches.
  std::vector<cv::Mat> grey, colour;
  kagami::FootageReader reader(streamed);
  auto take = [&](int, const kagami::FootageImage& image) {
    grey.push_back(kagami::Footage::grey_at(image, 2));
    colour.push_back(streamed.colour_at(image, 2));
  };
  std::vector<int> first, second;
  for (int f = 40; f <= 50; ++f) first.push_back(f);
  for (int f = 51; f <= 60; ++f) second.push_back(f);
  reader.each(first, take);
  reader.each(second, take);
  ASSERT_EQ(grey.size(), 21u);
  for (int f = 40; f <= 60; ++f) {
    const cv::Mat a = kept.image(2, f), b = grey[f - 40];
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "frame " << f;
    EXPECT_EQ(cv::norm(kept.colour_image(2, f), colour[f - 40], cv::NORM_INF), 0.0) << f;
  }
  EXPECT_EQ(kept.image(0, 60).type(), CV_32F);
  fs::remove_all(dir);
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
