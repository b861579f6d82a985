// The BlazePose GHUM landmark network on cv::dnn: a rotated 256x256 crop in, 39 points (image,
// depth, visibility, presence), the pose-present score and world points out.
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blazepose.hpp"

namespace kagami::blazepose {

namespace {

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

}  // namespace

cv::Mat input_blob(const cv::Mat& bgr, double scale, double mean, bool nhwc) {
  if (!nhwc) {
    return cv::dnn::blobFromImage(bgr, scale, cv::Size(), cv::Scalar::all(mean), true, false);
  }
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  cv::Mat values;
  rgb.convertTo(values, CV_32FC3, scale, -mean * scale);
  const int shape[] = {1, bgr.rows, bgr.cols, 3};
  return cv::Mat(4, shape, CV_32F, values.data).clone();
}

void identify_outputs(cv::dnn::Net& net, int input, const std::vector<size_t>& sizes,
                      const std::string& path, std::vector<std::string>* outputs, bool* nhwc) {
  const std::vector<std::string> names = net.getUnconnectedOutLayersNames();
  const cv::Mat blank(input, input, CV_8UC3, cv::Scalar::all(0));
  std::vector<cv::Mat> results;
  for (const bool layout : {false, true}) {
    try {
      net.setInput(input_blob(blank, 1.0, 0.0, layout));
      net.forward(results, names);
      *nhwc = layout;
      break;
    } catch (const cv::Exception&) {
      results.clear();
    }
  }
  if (results.empty()) throw LandmarksError(path + ": the network does not take a " +
                                            std::to_string(input) + "x" + std::to_string(input) +
                                            " RGB image (not a BlazePose model?)");
  outputs->clear();
  for (const size_t size : sizes) {
    size_t k = 0;
    while (k < results.size() && results[k].total() != size) ++k;
    if (k == results.size()) {
      throw LandmarksError(path + ": no output of " + std::to_string(size) +
                           " values (not the BlazePose model this pass expects?)");
    }
    outputs->push_back(names[k]);
  }
}

cv::dnn::Net read_onnx(const std::string& path) {
  try {
    cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
    if (net.empty()) throw LandmarksError(path + ": OpenCV read no network from it");
    net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    return net;
  } catch (const cv::Exception& e) {
    throw LandmarksError(path + ": not an ONNX network OpenCV can run (" + e.msg + ")");
  }
}

LandmarkNet::LandmarkNet(const std::string& onnx_path) : net_(read_onnx(onnx_path)) {
  identify_outputs(net_, kLandmarkInput, {kNetworkPoints * 5, 1, kNetworkPoints * 3}, onnx_path,
                   &outputs_, &nhwc_);
}

NetworkResult LandmarkNet::run(const cv::Mat& image, const Crop& crop) {
  cv::Mat input;
  cv::warpAffine(image, input, crop_affine(crop, kLandmarkInput),
                 cv::Size(kLandmarkInput, kLandmarkInput),
                 cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  net_.setInput(input_blob(input, 1.0 / 255, 0.0, nhwc_));
  std::vector<cv::Mat> out;
  net_.forward(out, outputs_);
  const float* screen = out[0].ptr<float>();
  const float* world = out[2].ptr<float>();
  NetworkResult result;
  result.score = out[1].ptr<float>()[0];
  result.points.resize(kNetworkPoints);
  const double c = std::cos(crop.rotation), s = std::sin(crop.rotation);
  const double depth_scale = crop.size / kLandmarkInput;
  for (int i = 0; i < kNetworkPoints; ++i) {
    const float* p = screen + 5 * i;
    Landmark& l = result.points[i];
    const Eigen::Vector2d xy = crop_to_image(crop, p[0], p[1], kLandmarkInput);
    l.image = {xy.x(), xy.y(), p[2] * depth_scale};
    l.visibility = sigmoid(p[3]);
    l.presence = sigmoid(p[4]);
    // World points come in the crop's axes: turned back by the crop's rotation, as the image.
    const float* w = world + 3 * i;
    l.world = {c * w[0] - s * w[1], s * w[0] + c * w[1], w[2]};
  }
  return result;
}

}  // namespace kagami::blazepose
