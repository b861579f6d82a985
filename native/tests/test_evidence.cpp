// What the solver reads from the footage, without a solve: the median background, foreground
// masks of a square moving over a plain background, and the background pull's targets.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "solve/evidence.hpp"

namespace {

// Frame i: a grey 0.5 background (BGR) with a bright 6x6 square whose corner moves 6 px a frame.
cv::Mat frame_with_square(int i) {
  cv::Mat image(24, 48, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  image(cv::Rect(6 * i, 9, 6, 6)).setTo(cv::Scalar(0.9, 0.9, 0.9));
  return image;
}

kagami::Footage footage_of_squares(int n) {
  kagami::Footage footage;
  footage.frame_begin = 1;
  footage.frame_end = n;
  footage.width = 48;
  footage.height = 24;
  footage.colour_level = 0;
  for (int i = 0; i < n; ++i) footage.kept.push_back({cv::Mat(), frame_with_square(i)});
  return footage;
}

TEST(Evidence, TheMedianBackgroundLeavesOutWhatMoves) {
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 7; ++i) frames.push_back(frame_with_square(i));
  const cv::Mat background = kagami::median_background(frames, nullptr);
  for (int y = 0; y < background.rows; ++y)
    for (int x = 0; x < background.cols; ++x)
      EXPECT_FLOAT_EQ(background.at<cv::Vec3f>(y, x)[1], 0.5f) << x << "," << y;
}

TEST(Evidence, ForegroundMasksHoldTheSquareAlone) {
  const kagami::Footage footage = footage_of_squares(7);
  const std::vector<cv::Mat> masks = kagami::foreground_masks(footage, 0, 0.1, nullptr);
  ASSERT_EQ(masks.size(), 7u);
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(masks[i].at<unsigned char>(12, 6 * i + 3), 255) << "frame " << i;
    EXPECT_EQ(masks[i].at<unsigned char>(2, 2), 0) << "frame " << i;
    EXPECT_EQ(masks[i].at<unsigned char>(21, 45), 0) << "frame " << i;
  }
}

TEST(Evidence, PullTargetsAreTheNearestUncoveredForeground) {
  cv::Mat foreground = cv::Mat::zeros(20, 30, CV_8U);
  foreground(cv::Rect(20, 5, 4, 4)).setTo(255);  // uncovered foreground
  foreground(cv::Rect(2, 5, 4, 4)).setTo(255);   // foreground the model covers
  kagami::LinkIdBuffer ids;
  ids.width = 30;
  ids.height = 20;
  ids.id.assign(30 * 20, -1);
  ids.depth.assign(30 * 20, 0.f);
  for (int y = 5; y < 9; ++y)
    for (int x = 2; x < 6; ++x) ids.id[y * 30 + x] = 0;
  const kagami::PullFrame pf = kagami::pull_frame(foreground, ids);
  // From (10, 6) the nearest uncovered foreground pixel is (20, 6), not the covered blob.
  const int label = pf.label.at<int>(6, 10);
  ASSERT_GT(label, 0);
  ASSERT_LT(label, static_cast<int>(pf.at.size()));
  EXPECT_EQ(pf.at[label], cv::Point(20, 6));
  EXPECT_NEAR(pf.distance.at<float>(6, 10), 10.0f, 0.5f);
  EXPECT_THROW(kagami::pull_frame(cv::Mat::zeros(10, 10, CV_8U), ids), std::logic_error);
}

}  // namespace
