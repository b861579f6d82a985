// The converted BlazePose `full` landmark model and the detector (build/models, made by
// tools/landmark_model) in OpenCV's DNN: on a stored crop of the walk sample they give what the
// original TFLite models gave, and the landmarks sit on the person's true joints.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>

#include "kagami/motion.hpp"

namespace {

const std::string kData = std::string(KAGAMI_SOURCE_DIR) + "/native/tests/data/";
const std::string kModelDir = std::string(KAGAMI_BUILD_DIR) + "/models/";
const std::string kModel = kModelDir + "pose_landmark_full.onnx";

struct LandmarkRun {
  cv::Mat landmarks;  // 39 x 5: x, y (crop px), z, visibility logit, presence logit
  cv::Mat world;      // 39 x 3, metres
  float pose_score = 0;
};

LandmarkRun run_full_model(const cv::Mat& crop_bgr) {
  cv::dnn::Net net = cv::dnn::readNetFromONNX(kModel);
  // RGB in [0, 1], NCHW, as the model was trained.
  net.setInput(cv::dnn::blobFromImage(crop_bgr, 1.0 / 255.0, cv::Size(256, 256), cv::Scalar(),
                                      /*swapRB=*/true, /*crop=*/false));
  std::vector<cv::Mat> out;
  net.forward(out, std::vector<cv::String>{"Identity", "Identity_1", "Identity_4"});
  LandmarkRun run;
  run.landmarks = out[0].reshape(1, 39);
  run.pose_score = out[1].ptr<float>()[0];
  run.world = out[2].reshape(1, 39);
  return run;
}

class LandmarkModel : public ::testing::Test {
 protected:
  void SetUp() override {
#ifdef KAGAMI_NO_LANDMARK_MODELS
    GTEST_SKIP() << "configured with KAGAMI_LANDMARK_MODELS=OFF: no landmark models";
#endif
    ASSERT_TRUE(std::filesystem::exists(kModel))
        << kModel << " is missing: the build's landmark_models target makes it";
    crop_ = cv::imread(kData + "walk_crop.png", cv::IMREAD_COLOR);
    ASSERT_EQ(crop_.size(), cv::Size(256, 256));
    expected_ = kagami::read_json_file(kData + "walk_crop.json");
    run_ = run_full_model(crop_);
  }
  cv::Mat crop_;
  nlohmann::json expected_;
  LandmarkRun run_;
};

TEST_F(LandmarkModel, MatchesTheTfliteReferenceOnAStoredCrop) {
  // The conversion changes layout, not arithmetic: across the walk sample's crops cv::dnn and
  // the TFLite interpreter differ by at most ~1e-3 in any landmark value.
  double worst = 0, worst_world = 0;
  for (int i = 0; i < 33; ++i) {
    for (int k = 0; k < 5; ++k) {
      const double ref = expected_["landmarks"][i][k];
      worst = std::max(worst, std::abs(run_.landmarks.at<float>(i, k) - ref));
    }
    for (int k = 0; k < 3; ++k) {
      const double ref = expected_["world_landmarks"][i][k];
      worst_world = std::max(worst_world, std::abs(run_.world.at<float>(i, k) - ref));
    }
  }
  EXPECT_LT(worst, 0.01) << "largest difference in x, y (crop px), z or a logit";
  EXPECT_LT(worst_world, 1e-4) << "largest difference in a world landmark (m)";
  EXPECT_NEAR(run_.pose_score, expected_["pose_score"].get<double>(), 1e-4);
  EXPECT_GT(run_.pose_score, 0.9) << "the person is in the crop";
}

TEST_F(LandmarkModel, DetectorMatchesTheTfliteReferenceAndFindsThePerson) {
  // The detector is the model with sparse (DENSIFY) weights, DEPTH_TO_SPACE and CONCATENATION.
  cv::dnn::Net net = cv::dnn::readNetFromONNX(kModelDir + "pose_detection.onnx");
  // RGB in [-1, 1]: (x - 127.5) / 127.5, the crop resized to 224x224.
  net.setInput(cv::dnn::blobFromImage(crop_, 1.0 / 127.5, cv::Size(224, 224),
                                      cv::Scalar(127.5, 127.5, 127.5), /*swapRB=*/true,
                                      /*crop=*/false));
  std::vector<cv::Mat> out;
  net.forward(out, std::vector<cv::String>{"Identity", "Identity_1"});
  const cv::Mat boxes = out[0].reshape(1, 2254), scores = out[1].reshape(1, 2254);
  double worst = 0;
  for (const auto& anchor : expected_["detector"]) {
    const int i = anchor["anchor"];
    worst = std::max(worst, std::abs(scores.at<float>(i, 0) - anchor["score_logit"].get<double>()));
    for (int k = 0; k < 12; ++k)
      worst = std::max(worst, std::abs(boxes.at<float>(i, k) - anchor["values"][k].get<double>()));
  }
  EXPECT_LT(worst, 0.01) << "largest difference at the reference's five strongest anchors";
  double best = 0;
  cv::minMaxLoc(scores, nullptr, &best);
  EXPECT_GT(1.0 / (1.0 + std::exp(-best)), 0.5) << "the detector's best score (sigmoid)";
}

TEST_F(LandmarkModel, HipsKneesAndAnklesSitOnTheTrueJoints) {
  // MediaPipe's landmark index of each joint and the rig link whose joint it is.
  const std::vector<std::pair<int, std::string>> legs = {{23, "thigh_l"}, {24, "thigh_r"},
                                                         {25, "shin_l"},  {26, "shin_r"},
                                                         {27, "foot_l"},  {28, "foot_r"}};
  // Crop pixels to footage pixels: the crop is an axis-aligned scaling of the frame.
  const double crop_per_frame_px = expected_["frame_to_crop"][0][0];
  for (const auto& [index, link] : legs) {
    const auto& truth = expected_["true_joints_in_crop"][link];
    const double dx = run_.landmarks.at<float>(index, 0) - truth[0].get<double>();
    const double dy = run_.landmarks.at<float>(index, 1) - truth[1].get<double>();
    EXPECT_LT(std::hypot(dx, dy) / crop_per_frame_px, 15.0)
        << "landmark " << index << " (" << link << ") is this many footage px off its joint";
  }
}

}  // namespace
