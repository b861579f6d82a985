// cv::dnn speed of the converted BlazePose models (build/models) per 256x256 crop (224x224 frame
// for the detector), on the stored walk crop, at one and two threads. "CPU" is the whole
// process's CPU time (both threads), "Time" the wall clock.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

namespace {

// The outputs a landmark pass reads: landmarks, pose score, world landmarks; the detector's two.
const std::vector<cv::String> kLandmarkOutputs = {"Identity", "Identity_1", "Identity_4"};
const std::vector<cv::String> kDetectorOutputs = {"Identity", "Identity_1"};

void BM_LandmarkModel(benchmark::State& state, const std::string& model, int threads) {
  const std::string path = std::string(KAGAMI_BUILD_DIR) + "/models/" + model + ".onnx";
  if (!std::filesystem::exists(path)) {
    state.SkipWithError((path + " is missing: the build's landmark_models target makes it").c_str());
    return;
  }
  const bool detector = model == "pose_detection";
  const cv::Mat crop =
      cv::imread(std::string(KAGAMI_SOURCE_DIR) + "/native/tests/data/walk_crop.png");
  const int side = detector ? 224 : 256;
  const cv::Mat blob =
      detector ? cv::dnn::blobFromImage(crop, 1.0 / 127.5, cv::Size(side, side),
                                        cv::Scalar(127.5, 127.5, 127.5), true, false)
               : cv::dnn::blobFromImage(crop, 1.0 / 255.0, cv::Size(side, side), cv::Scalar(),
                                        true, false);
  const int previous_threads = cv::getNumThreads();
  cv::setNumThreads(threads);
  cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
  std::vector<cv::Mat> out;
  const auto& names = detector ? kDetectorOutputs : kLandmarkOutputs;
  net.setInput(blob);
  net.forward(out, names);  // the first run allocates and picks kernels
  for (auto _ : state) {
    net.setInput(blob);
    net.forward(out, names);
    benchmark::DoNotOptimize(out[0].data);
  }
  cv::setNumThreads(previous_threads);
}

#define KAGAMI_MODEL_BENCH(model)                                               \
  BENCHMARK_CAPTURE(BM_LandmarkModel, model##_1thread, #model, 1)               \
      ->Unit(benchmark::kMillisecond)                                           \
      ->MeasureProcessCPUTime()                                                 \
      ->UseRealTime();                                                          \
  BENCHMARK_CAPTURE(BM_LandmarkModel, model##_2threads, #model, 2)              \
      ->Unit(benchmark::kMillisecond)                                           \
      ->MeasureProcessCPUTime()                                                 \
      ->UseRealTime()

KAGAMI_MODEL_BENCH(pose_landmark_lite);
KAGAMI_MODEL_BENCH(pose_landmark_full);
KAGAMI_MODEL_BENCH(pose_landmark_heavy);
KAGAMI_MODEL_BENCH(pose_detection);

}  // namespace
