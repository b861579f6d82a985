// BlazePose's person detector on cv::dnn: the whole frame letterboxed to 224x224, SSD anchors
// decoded into boxes with keypoints (hip centre, body extent), weighted non-maximum suppression.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blazepose.hpp"

namespace kagami::blazepose {

namespace {

constexpr int kDetectorInput = 224;
constexpr int kBoxValues = 12;        // box centre x, y, width, height, then 4 keypoints (x, y)
constexpr double kOverlap = 0.3;      // boxes overlapping more than this (IoU) are one person
constexpr double kScoreClip = 100.0;  // raw scores are clipped before the sigmoid

struct Candidate {
  double score;
  Eigen::Vector4d box;  // x0, y0, x1, y1 (input 0-1)
  Eigen::Matrix<double, 8, 1> keypoints;
};

double overlap(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  const double w = std::min(a[2], b[2]) - std::max(a[0], b[0]);
  const double h = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (w <= 0 || h <= 0) return 0;
  const double inter = w * h;
  const double area_a = (a[2] - a[0]) * (a[3] - a[1]), area_b = (b[2] - b[0]) * (b[3] - b[1]);
  return inter / (area_a + area_b - inter);
}

// MediaPipe's weighted suppression: the best remaining box and every box overlapping it are
// one detection, their keypoints averaged by score.
std::vector<Candidate> weighted_suppression(std::vector<Candidate> candidates) {
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  std::vector<Candidate> kept;
  std::vector<bool> used(candidates.size(), false);
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (used[i]) continue;
    Candidate merged = candidates[i];
    Eigen::Vector4d box = Eigen::Vector4d::Zero();
    Eigen::Matrix<double, 8, 1> keypoints = Eigen::Matrix<double, 8, 1>::Zero();
    double weight = 0;
    for (size_t j = i; j < candidates.size(); ++j) {
      if (used[j] || overlap(candidates[i].box, candidates[j].box) <= kOverlap) continue;
      used[j] = true;
      box += candidates[j].score * candidates[j].box;
      keypoints += candidates[j].score * candidates[j].keypoints;
      weight += candidates[j].score;
    }
    merged.box = box / weight;
    merged.keypoints = keypoints / weight;
    kept.push_back(merged);
  }
  return kept;
}

}  // namespace

std::vector<Eigen::Vector2d> pose_detector_anchors() {
  // Layers of equal stride share one feature map; each layer adds two anchors per cell (its
  // aspect ratio 1 and the interpolated scale). Fixed anchor size: only the centres matter.
  const int strides[] = {8, 16, 32, 32, 32};
  const int layers = 5;
  std::vector<Eigen::Vector2d> anchors;
  for (int layer = 0; layer < layers;) {
    int last = layer;
    while (last < layers && strides[last] == strides[layer]) ++last;
    const int per_cell = 2 * (last - layer);
    const int cells = (kDetectorInput + strides[layer] - 1) / strides[layer];
    for (int y = 0; y < cells; ++y) {
      for (int x = 0; x < cells; ++x) {
        for (int k = 0; k < per_cell; ++k) anchors.emplace_back((x + 0.5) / cells, (y + 0.5) / cells);
      }
    }
    layer = last;
  }
  return anchors;
}

PoseDetector::PoseDetector(const std::string& onnx_path)
    : net_(read_onnx(onnx_path)), anchors_(pose_detector_anchors()) {
  identify_outputs(net_, kDetectorInput, {anchors_.size() * kBoxValues, anchors_.size()},
                   onnx_path, &outputs_, &nhwc_);
}

std::vector<Detection> PoseDetector::detect(const cv::Mat& image, double min_score) {
  // Letterboxed: the frame scaled to fit the square, centred, black around it.
  const double scale = double(kDetectorInput) / std::max(image.cols, image.rows);
  const double pad_x = (kDetectorInput - image.cols * scale) / 2;
  const double pad_y = (kDetectorInput - image.rows * scale) / 2;
  // Pixel centres: input x + 0.5 = (image u + 0.5) * scale + pad.
  const cv::Matx23d to_input(scale, 0, pad_x + 0.5 * scale - 0.5, 0, scale,
                             pad_y + 0.5 * scale - 0.5);
  cv::Mat input;
  cv::warpAffine(image, input, to_input, cv::Size(kDetectorInput, kDetectorInput),
                 cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  net_.setInput(input_blob(input, 1.0 / 127.5, 127.5, nhwc_));
  std::vector<cv::Mat> out;
  net_.forward(out, outputs_);
  const float* boxes = out[0].ptr<float>();
  const float* scores = out[1].ptr<float>();
  std::vector<Candidate> candidates;
  const double raw_min = std::log(min_score / (1 - min_score));
  for (size_t a = 0; a < anchors_.size(); ++a) {
    const double raw = std::clamp<double>(scores[a], -kScoreClip, kScoreClip);
    if (raw < raw_min) continue;
    const float* r = boxes + kBoxValues * a;
    const Eigen::Vector2d& anchor = anchors_[a];
    Candidate c;
    c.score = 1.0 / (1.0 + std::exp(-raw));
    const double cx = r[0] / kDetectorInput + anchor.x(), cy = r[1] / kDetectorInput + anchor.y();
    const double w = r[2] / kDetectorInput, h = r[3] / kDetectorInput;
    c.box = {cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2};
    for (int k = 0; k < 4; ++k) {
      c.keypoints[2 * k] = r[4 + 2 * k] / kDetectorInput + anchor.x();
      c.keypoints[2 * k + 1] = r[5 + 2 * k] / kDetectorInput + anchor.y();
    }
    candidates.push_back(c);
  }
  auto to_image = [&](double x, double y) {  // input 0-1 (edges) -> footage pixel centres
    return Eigen::Vector2d((x * kDetectorInput - pad_x) / scale - 0.5,
                           (y * kDetectorInput - pad_y) / scale - 0.5);
  };
  std::vector<Detection> detections;
  for (const Candidate& c : weighted_suppression(std::move(candidates))) {
    Detection d;
    d.score = c.score;
    d.hip_centre = to_image(c.keypoints[0], c.keypoints[1]);
    d.extent = to_image(c.keypoints[2], c.keypoints[3]);
    d.crop = crop_from_points(d.hip_centre, d.extent);
    detections.push_back(d);
  }
  return detections;
}

}  // namespace kagami::blazepose
