// Body landmarks: every frame of a shot through the BlazePose GHUM landmark network (cv::dnn),
// cropped from the keyed poses, the previous frame's landmarks or the person detector, and the
// optional kagami-landmarks/1 file that keeps the result with what makes it fresh.
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/shot.hpp"

namespace kagami {

// Bad landmark files, missing models, stale files: one line naming the file and what is wrong.
struct LandmarksError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

constexpr int kLandmarkCount = 33;  // BlazePose's body landmarks (its two crop points are not kept)
// BlazePose's names, in the network's order ("nose", "left_eye_inner", ... "right_foot_index").
const std::array<const char*, kLandmarkCount>& landmark_names();

// A square crop of the footage, rotated so that the person stands upright in it (MediaPipe's).
struct Crop {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  // footage pixels (0,0 = top-left centre)
  double size = 0;                                   // side, footage pixels
  double rotation = 0;  // radians; the crop's up is the image's (sin r, -cos r)
};

// Where a frame's crop came from.
enum class CropSource { Keys, Previous, Detector, None };
const char* crop_source_name(CropSource source);  // "keys", "previous", "detector", "none"

struct Landmark {
  Eigen::Vector3d image = Eigen::Vector3d::Zero();  // x, y footage pixels; z the network's depth
                                                    // relative to the hips, same pixel scale
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // metres, hip-centred, camera-aligned axes
                                                    // (x right, y down, z away)
  double visibility = 0, presence = 0;              // probabilities 0-1
};

struct LandmarkFrame {
  int frame = 0;
  double score = 0;  // the network's pose-present probability; 0 where no person was found
  CropSource source = CropSource::None;
  Crop crop;                     // meaningful when source != None
  std::vector<Landmark> points;  // kLandmarkCount, or empty where no person was found
};

// What a landmarks file was made from, to tell whether it still fits a shot.
struct FootageIdentity {
  std::string path;             // the footage as the shot resolves it, absolute
  std::int64_t bytes = 0;       // file size; an image sequence: the range's images together
  std::int64_t mtime_ns = 0;    // modification time (ns since 1970); a sequence: the newest
  int width = 0, height = 0;    // frame size, pixels
};
struct ModelIdentity {
  std::string file;            // file name, without folder ("pose_landmark_full.onnx")
  std::int64_t bytes = 0;
  std::string sha256;          // first 16 hex digits of the file's SHA-256
};

struct Landmarks {
  FootageIdentity footage;
  int frame_begin = 0, frame_end = -1;  // the shot's range, inclusive
  ModelIdentity model, detector;
  std::vector<LandmarkFrame> frames;  // one per frame of the range, in order
  nlohmann::json report = nlohmann::json::object();  // seconds, frames/s, mean score, sources
  const LandmarkFrame* find(int frame) const;        // nullptr outside the range
};

// The landmark network's files: `variant` is "lite", "full" or "heavy".
struct LandmarkModels {
  std::string landmark, detector;  // paths of pose_landmark_<variant>.onnx, pose_detection.onnx
};
// The folder the models are looked for in by default: $KAGAMI_MODELS when set, else the build's
// models folder (the CMake cache path KAGAMI_MODELS_DIR, normally build/models).
std::string default_models_dir();
// The model files in `dir` (empty: default_models_dir()). Throws LandmarksError naming the
// missing file and the build step that makes it, or an unknown variant.
LandmarkModels find_landmark_models(const std::string& dir, const std::string& variant);

struct LandmarkProgress {
  int done = 0, total = 0;  // frames with their landmarks
  double fraction = 0;      // 0-1
  std::string stage;        // "models", "landmarks"
};

struct LandmarkOptions {
  std::string models_dir;        // empty: default_models_dir()
  std::string variant = "full";  // "lite", "full" or "heavy"
  double min_score = 0.5;        // pose-present probability below which a crop has lost the person
  int threads = 0;               // frames run at once (0: OpenCV's thread count)
  std::function<void(const LandmarkProgress&)> progress;  // called from the calling thread
  const std::atomic<bool>* cancel = nullptr;  // when set to true, the pass throws Cancelled
};

// Runs every frame of the shot's range through the landmark network. Throws LandmarksError
// (models missing or unreadable), FootageError (footage unreadable), Cancelled (footage.hpp).
// Frames where no crop finds a person get score 0, source None and no points (not an error).
Landmarks run_landmarks(const Shot& shot, const LandmarkOptions& options);

// The identity of the shot's footage over its range (stats the files; FootageError when missing).
FootageIdentity footage_identity(const Shot& shot);
// The identity of a model file (reads and hashes it; LandmarksError when unreadable).
ModelIdentity model_identity(const std::string& path);

nlohmann::json landmarks_to_json(const Landmarks& landmarks);
// Validates a kagami-landmarks/1 document; `where` (the file) prefixes the one-line errors.
Landmarks landmarks_from_json(const nlohmann::json& document, const std::string& where);
// Written beside `path` and renamed over it, so no half-written file is ever left.
void write_landmarks(const std::string& path, const Landmarks& landmarks);
Landmarks read_landmarks(const std::string& path);

// Why `landmarks` (read from `where`) do not fit the shot with these models: one line per
// problem (another footage, another range, another model); empty when fresh.
std::vector<std::string> landmarks_staleness(const Landmarks& landmarks, const Shot& shot,
                                             const LandmarkModels& models,
                                             const std::string& where);
// The file when it exists, is valid and fresh; throws LandmarksError with its first problem.
Landmarks read_fresh_landmarks(const std::string& path, const Shot& shot,
                               const LandmarkModels& models);

// A BlazePose landmark with a direct counterpart in the body: a link's joint or its tip.
struct LandmarkJoint {
  int landmark;  // index into landmark_names()
  int link;      // index into the model's links
  bool tip;      // the link's tip rather than its joint
};
// The pairs the body's links allow, found by the default body's link names (shoulders, elbows,
// wrists: upperarm/forearm/hand joints; hips, knees, ankles: thigh/shin/foot joints; toes: the
// foot tips). Links with other names get none.
std::vector<LandmarkJoint> landmark_joints(const Model& model);

}  // namespace kagami
