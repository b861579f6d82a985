// Internal parts of the landmark pass: crop geometry, the BlazePose landmark network and the
// person detector on cv::dnn, and the SHA-256 that identifies model files.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <string>
#include <vector>

#include "kagami/landmarks.hpp"
#include "kagami/shot.hpp"
#include "kagami/spline.hpp"

namespace kagami::blazepose {

// The landmark network's input side and its number of outputs (33 body points, then the hip
// centre and a point whose distance from it is the body's extent, both for the next crop).
constexpr int kLandmarkInput = 256;
constexpr int kNetworkPoints = 39;
constexpr int kHipCentre = 33, kExtentPoint = 34;

// MediaPipe's crop from a centre and an extent point: the square of side 2.5 |extent - centre|
// (twice the distance, widened by 1.25), rotated so that centre -> extent points up in it.
Crop crop_from_points(const Eigen::Vector2d& centre, const Eigen::Vector2d& extent);
// Footage pixel of the crop point (x, y), given in input pixels 0..input (edges, as the
// network reports them).
Eigen::Vector2d crop_to_image(const Crop& crop, double x, double y, int input);
// The 2x3 map from input pixel centres to footage pixels, for cv::warpAffine's inverse map.
cv::Matx23d crop_affine(const Crop& crop, int input);

// The crop the keyed poses give at a frame: the rig projected through the shot's camera, its
// hip centre (thigh joints, else the root), its shoulder centre (upper-arm joints, else the root
// link's tip) for the rotation and its farthest joint or tip for the extent. False when the
// hips are behind the camera or nothing else projects.
bool crop_from_pose(const Shot& shot, const Pose& pose, Crop* crop);

// The 8-bit BGR image as a network's input: RGB, (pixel - mean) * scale, NCHW or NHWC.
cv::Mat input_blob(const cv::Mat& bgr, double scale, double mean, bool nhwc);
// Reads an ONNX network for OpenCV's own CPU backend; LandmarksError naming the file otherwise.
cv::dnn::Net read_onnx(const std::string& path);
// Finds which of a network's outputs are which by their sizes (converters name them freely)
// and whether its input is NCHW or NHWC by trying a blank image; once, at load.
void identify_outputs(cv::dnn::Net& net, int input, const std::vector<size_t>& sizes,
                      const std::string& path, std::vector<std::string>* outputs, bool* nhwc);

// One frame's network output before it is kept: all 39 points.
struct NetworkResult {
  double score = 0;
  std::vector<Landmark> points;  // kNetworkPoints
};

// The landmark network on one thread (a cv::dnn::Net must not run on two at once).
class LandmarkNet {
 public:
  explicit LandmarkNet(const std::string& onnx_path);
  // `image`: 8-bit BGR footage. The crop is cut, run and mapped back into footage pixels.
  NetworkResult run(const cv::Mat& image, const Crop& crop);

 private:
  cv::dnn::Net net_;
  std::vector<std::string> outputs_;  // landmarks (39x5), pose-present score, world (39x3)
  bool nhwc_ = false;                 // the input wants height, width, channels
};

struct Detection {
  double score = 0;
  Eigen::Vector2d hip_centre, extent;  // footage pixels (the detector's keypoints 0 and 1)
  Crop crop;                           // crop_from_points(hip_centre, extent)
};

// BlazePose's person detector: 224x224 input, SSD anchors, boxes with four keypoints.
class PoseDetector {
 public:
  explicit PoseDetector(const std::string& onnx_path);
  // Every person found with at least min_score, best first (weighted non-maximum suppression).
  std::vector<Detection> detect(const cv::Mat& image, double min_score);

 private:
  cv::dnn::Net net_;
  std::vector<std::string> outputs_;  // boxes (2254x12), scores (2254x1)
  bool nhwc_ = false;
  std::vector<Eigen::Vector2d> anchors_;  // centres, 0-1 of the input square
};

// The SSD anchor centres of MediaPipe's pose detector (its anchor calculator's options: five
// layers of strides 8, 16, 32, 32, 32 on 224x224, two fixed-size anchors per layer and cell).
std::vector<Eigen::Vector2d> pose_detector_anchors();

// SHA-256 of a file as 64 hex digits; empty when the file cannot be read.
std::string sha256_file(const std::string& path);
std::string sha256_hex(const std::string& bytes);

}  // namespace kagami::blazepose
