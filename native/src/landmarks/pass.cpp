// The landmark pass: every frame of a shot's range through the landmark network. Frames the
// keys span are cropped from the keyed poses and run in parallel; a frame whose crop lost the
// person is cropped from its neighbour's landmarks, then from the person detector.
#include <sys/stat.h>

#include <chrono>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "blazepose.hpp"
#include "kagami/footage.hpp"

#ifndef KAGAMI_MODELS_DIR
#define KAGAMI_MODELS_DIR "models"
#endif

namespace kagami {

namespace {

using namespace blazepose;

// Frames decoded and cropped from the keys at once: enough work for every thread, little memory.
constexpr int kChunk = 24;
// Crops smaller than this (pixels) come from landmarks that collapsed: not a person.
constexpr double kMinCropSize = 16;

const char* const kModelsBuildStep =
    "the build makes the model files (cmake --build build, target landmark_models: it fetches "
    "@mediapipe/pose and converts it, see docs/landmarks.md)";

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// An 8-bit BGR copy of whatever the footage decodes to (grey, BGRA, 16-bit): the decoder
// reuses its buffer for the next frame.
cv::Mat to_bgr8(const cv::Mat& image) {
  cv::Mat eight = image;
  if (image.depth() != CV_8U) {
    image.convertTo(eight, CV_8U, image.depth() == CV_16U ? 1.0 / 257 : 255.0);
  }
  if (eight.channels() == 3) return eight.data == image.data ? eight.clone() : eight;
  cv::Mat bgr;
  cv::cvtColor(eight, bgr, eight.channels() == 4 ? cv::COLOR_BGRA2BGR : cv::COLOR_GRAY2BGR);
  return bgr;
}

bool usable(const Crop& crop, const cv::Mat& image) {
  return crop.size >= kMinCropSize && crop.size < 8.0 * std::max(image.cols, image.rows);
}

// The crop a network output asks for next: from its hip centre and extent points.
Crop own_crop(const NetworkResult& r) {
  return crop_from_points(r.points[kHipCentre].image.head<2>(),
                          r.points[kExtentPoint].image.head<2>());
}

// Two crops of the same person: centres within 8 % of the side, sizes within 15 %. On the
// samples a keyed crop and the network's own crop from it never differ by more than 5 % and
// 12 %; keys 0.6 m off on the tiny sample put them 9-15 % apart.
bool crops_agree(const Crop& a, const Crop& b) {
  return (a.centre - b.centre).norm() < 0.08 * a.size && b.size < 1.15 * a.size &&
         a.size < 1.15 * b.size;
}

// The most network runs for one keyed frame: the keyed crop, then the network's own crop from
// its answer while the two disagree.
constexpr int kMaxKeyedRuns = 3;

// A keyed crop through the network. Where the keys are off (the spline between keys, or a key
// posed loosely) the network answers inside the crop but draws its landmarks towards the crop's
// middle, 3-4 times farther from the joints than from a crop on the person (tiny, keys 0.6 m
// off: 20 against 5 px), and its own crop moves part of the way to the person: followed until
// it agrees with the crop it came from.
struct KeyedRun {
  NetworkResult result;
  Crop crop;
  int runs = 0;
};
KeyedRun run_keyed_crop(LandmarkNet& net, const cv::Mat& image, const Crop& keyed) {
  KeyedRun k;
  k.crop = keyed;
  for (;;) {
    k.result = net.run(image, k.crop);
    ++k.runs;
    const Crop own = own_crop(k.result);
    if (k.runs == kMaxKeyedRuns || crops_agree(k.crop, own) || !usable(own, image)) return k;
    k.crop = own;
  }
}

// What the pass holds from start to end.
struct Pass {
  Pass(const Shot& s, const LandmarkOptions& o) : shot(s), options(o) {}
  const Shot& shot;
  const LandmarkOptions& options;
  std::vector<std::unique_ptr<LandmarkNet>> nets;  // one per worker thread
  std::unique_ptr<PoseDetector> detector;
  std::vector<bool> keyed;             // per frame index: crop from the keys exists
  std::vector<Crop> keyed_crop;        // ... and is this
  std::vector<NetworkResult> results;  // per frame index: accepted network output
  std::vector<LandmarkFrame> frames;   // per frame index
  int key_first = 0;                   // frame index of the first key
  int done = 0, network_runs = 0, detector_runs = 0;
  int refined = 0;  // keyed frames run again from the network's own crop

  int count() const { return shot.frame_end - shot.frame_begin + 1; }

  void report_progress() const {
    if (!options.progress) return;
    LandmarkProgress p;
    p.done = done;
    p.total = count();
    p.fraction = double(done) / count();
    p.stage = "landmarks";
    options.progress(p);
  }

  void check_cancel() const {
    if (options.cancel && options.cancel->load()) throw Cancelled();
  }

  // Keeps a network output for frame index i when it found the person.
  bool accept(int i, const NetworkResult& r, const Crop& crop, CropSource source) {
    if (r.score < options.min_score) return false;
    results[i] = r;
    LandmarkFrame& f = frames[i];
    f.score = r.score;
    f.source = source;
    f.crop = crop;
    f.points.assign(r.points.begin(), r.points.begin() + kLandmarkCount);
    return true;
  }
};

void load_networks(Pass& pass, const LandmarkModels& models, int workers) {
  if (pass.options.progress) {
    LandmarkProgress p;
    p.total = pass.count();
    p.stage = "models";
    pass.options.progress(p);
  }
  for (int w = 0; w < workers; ++w) {
    pass.nets.push_back(std::make_unique<LandmarkNet>(models.landmark));
  }
  pass.detector = std::make_unique<PoseDetector>(models.detector);
}

// The crops of the frames the keys span (the spline holds still outside them).
void keyed_crops(Pass& pass) {
  const Shot& shot = pass.shot;
  pass.keyed.assign(pass.count(), false);
  pass.keyed_crop.assign(pass.count(), Crop());
  if (shot.keyframes.size() < 2) {  // no keys to crop from (Auto Keys on an unkeyed rig)
    pass.key_first = 0;
    return;
  }
  const MotionSpline spline =
      make_keyframe_spline(shot.body, shot.keyframes, resolve_settings(shot, "").tangents);
  const int first = std::max(shot.keyframes.front().frame, shot.frame_begin);
  const int last = std::min(shot.keyframes.back().frame, shot.frame_end);
  pass.key_first = first - shot.frame_begin;
  for (int frame = first; frame <= last; ++frame) {
    const int i = frame - shot.frame_begin;
    pass.keyed[i] = crop_from_pose(shot, spline.evaluate(shot.body, frame), &pass.keyed_crop[i]);
  }
}

// The chunk's keyed frames through the networks, one worker thread per network. cv::dnn's own
// parallel loops run serially inside (OpenCV does not nest them): frames, not layers, are what
// the cores share.
void run_keyed(Pass& pass, int begin, const std::vector<cv::Mat>& images) {
  std::vector<int> jobs;
  for (int k = 0; k < static_cast<int>(images.size()); ++k) {
    if (pass.keyed[begin + k] && usable(pass.keyed_crop[begin + k], images[k])) jobs.push_back(k);
  }
  std::vector<KeyedRun> out(jobs.size());
  std::atomic<size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&](const cv::Range& range) {
    LandmarkNet& net = *pass.nets[range.start];
    for (size_t j; (j = next++) < jobs.size();) {
      if (pass.options.cancel && pass.options.cancel->load()) return;
      try {
        out[j] = run_keyed_crop(net, images[jobs[j]], pass.keyed_crop[begin + jobs[j]]);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = jobs.size();
      }
    }
  };
  const int workers = static_cast<int>(pass.nets.size());
  if (workers > 1 && jobs.size() > 1) {
    cv::parallel_for_(cv::Range(0, workers), work, workers);
  } else {
    work(cv::Range(0, 1));
  }
  if (error) std::rethrow_exception(error);
  pass.check_cancel();
  for (size_t j = 0; j < jobs.size(); ++j) {
    const int i = begin + jobs[j];
    pass.network_runs += out[j].runs;
    pass.refined += out[j].runs > 1;
    pass.accept(i, out[j].result, out[j].crop, CropSource::Keys);
  }
}

// The detection to crop from: the one nearest the keyed crop when there is one, else the best.
const Detection* pick_detection(const std::vector<Detection>& found, const Crop* keyed) {
  if (found.empty()) return nullptr;
  if (!keyed) return &found.front();
  const Detection* best = &found.front();
  for (const Detection& d : found) {
    if ((d.crop.centre - keyed->centre).norm() < (best->crop.centre - keyed->centre).norm()) {
      best = &d;
    }
  }
  return best;
}

// A frame the keys did not crop well: from its neighbour in tracking order (`from`, -1 when
// none), else from the detector; no person when neither finds one.
void track(Pass& pass, int i, int from, const cv::Mat& image) {
  LandmarkNet& net = *pass.nets.front();
  if (from >= 0 && !pass.frames[from].points.empty()) {
    const Crop crop = own_crop(pass.results[from]);
    if (usable(crop, image)) {
      ++pass.network_runs;
      if (pass.accept(i, net.run(image, crop), crop, CropSource::Previous)) return;
    }
  }
  ++pass.detector_runs;
  const std::vector<Detection> found = pass.detector->detect(image, pass.options.min_score);
  const Detection* d = pick_detection(found, pass.keyed[i] ? &pass.keyed_crop[i] : nullptr);
  if (d && usable(d->crop, image)) {
    ++pass.network_runs;
    pass.accept(i, net.run(image, d->crop), d->crop, CropSource::Detector);
  }
}

// One chunk of frames [begin, begin + images.size()): keyed crops in parallel, then the others
// in order. Frames before the first key are kept in `early` to be tracked backwards from it.
void run_chunk(Pass& pass, int begin, const std::vector<cv::Mat>& images,
               std::vector<cv::Mat>& early) {
  run_keyed(pass, begin, images);
  for (int k = 0; k < static_cast<int>(images.size()); ++k) {
    const int i = begin + k;
    if (i < pass.key_first) {
      early[i] = images[k];
      continue;
    }
    pass.check_cancel();
    if (pass.frames[i].points.empty()) track(pass, i, i > pass.key_first ? i - 1 : -1, images[k]);
    ++pass.done;
    if (i == pass.key_first) {
      for (int e = i - 1; e >= 0; --e) {
        pass.check_cancel();
        track(pass, e, e + 1, early[e]);
        early[e].release();
        ++pass.done;
      }
    }
    pass.report_progress();
  }
}

nlohmann::json pass_report(const Pass& pass, double seconds, int workers) {
  nlohmann::json sources = nlohmann::json::object();
  for (CropSource s :
       {CropSource::Keys, CropSource::Previous, CropSource::Detector, CropSource::None}) {
    sources[crop_source_name(s)] = 0;
  }
  nlohmann::json no_person = nlohmann::json::array();
  double score = 0;
  for (const LandmarkFrame& f : pass.frames) {
    sources[crop_source_name(f.source)] = sources[crop_source_name(f.source)].get<int>() + 1;
    score += f.score;
    if (f.source == CropSource::None) no_person.push_back(f.frame);
  }
  return {{"seconds", seconds},
          {"frames_per_second", pass.count() / seconds},
          {"mean_score", score / pass.count()},
          {"sources", sources},
          {"no_person_frames", no_person},
          {"network_runs", pass.network_runs},
          {"detector_runs", pass.detector_runs},
          {"refined_keyed_frames", pass.refined},
          {"threads", workers},
          {"variant", pass.options.variant}};
}

}  // namespace

std::string default_models_dir() {
  const char* env = std::getenv("KAGAMI_MODELS");
  return env && *env ? std::string(env) : std::string(KAGAMI_MODELS_DIR);
}

LandmarkModels find_landmark_models(const std::string& dir, const std::string& variant) {
  if (variant != "lite" && variant != "full" && variant != "heavy") {
    throw LandmarksError("model: '" + variant + "' is not lite, full or heavy");
  }
  const std::string folder = dir.empty() ? default_models_dir() : dir;
  LandmarkModels m;
  m.landmark = folder + "/pose_landmark_" + variant + ".onnx";
  m.detector = folder + "/pose_detection.onnx";
  for (const std::string& file : {m.landmark, m.detector}) {
    if (!file_exists(file)) {
      throw LandmarksError("the landmark model '" + file + "' is missing: " + kModelsBuildStep);
    }
  }
  return m;
}

Landmarks run_landmarks(const Shot& shot, const LandmarkOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const LandmarkModels models = find_landmark_models(options.models_dir, options.variant);
  Landmarks result;
  result.footage = footage_identity(shot);
  result.frame_begin = shot.frame_begin;
  result.frame_end = shot.frame_end;
  result.model = model_identity(models.landmark);
  result.detector = model_identity(models.detector);

  Pass pass(shot, options);
  const int workers = std::max(1, options.threads > 0 ? options.threads : cv::getNumThreads());
  load_networks(pass, models, workers);
  keyed_crops(pass);
  pass.results.assign(pass.count(), NetworkResult());
  pass.frames.assign(pass.count(), LandmarkFrame());
  for (int i = 0; i < pass.count(); ++i) pass.frames[i].frame = shot.frame_begin + i;

  std::vector<cv::Mat> chunk, early(std::max(pass.key_first, 0));
  int chunk_begin = 0;
  for_each_footage_image(
      shot.footage_path, shot.first_frame, shot.frame_begin, shot.frame_end, options.cancel,
      [&](int frame, const cv::Mat& image) {
        chunk.push_back(to_bgr8(image));
        if (static_cast<int>(chunk.size()) == kChunk || frame == shot.frame_end) {
          run_chunk(pass, chunk_begin, chunk, early);
          chunk_begin += static_cast<int>(chunk.size());
          chunk.clear();
        }
      });
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.report = pass_report(pass, seconds, workers);
  result.frames = std::move(pass.frames);
  return result;
}

}  // namespace kagami
