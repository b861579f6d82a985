// kagami-landmarks-bench: the landmark pass on rendered clips against their truth: per clip and
// per joint the 2-D error (px) of the landmarks that have a counterpart in the body, the
// left/right swaps, and the pass's speed (frames/s, whole pass). A benchmark: it asserts nothing.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "kagami/kinematics.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace {

// The table's joints: a landmark pair (left, right) and its name.
struct Column {
  const char* name;
  int left, right;
};
const Column kColumns[] = {{"shoulder", 11, 12}, {"elbow", 13, 14}, {"wrist", 15, 16},
                           {"hip", 23, 24},      {"knee", 25, 26},  {"ankle", 27, 28},
                           {"toe", 31, 32}};

struct ClipResult {
  std::string name;
  int frames = 0, person_frames = 0, detector_frames = 0, swapped_frames = 0;
  double fps = 0, mean_score = 0;
  std::map<std::string, std::vector<double>> errors;  // column -> per point and frame
  std::vector<double> all;
};

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The true image point of every landmark with a counterpart, for one frame; NaN off the image.
std::map<int, Eigen::Vector2d> true_points(const kagami::Shot& shot,
                                           const std::vector<kagami::LandmarkJoint>& joints,
                                           const kagami::Pose& pose) {
  kagami::Kinematics kin;
  kagami::forward_kinematics(shot.body, pose, kin);
  std::map<int, Eigen::Vector2d> out;
  for (const kagami::LandmarkJoint& j : joints) {
    const Eigen::Vector3d& p = j.tip ? kin.tip[j.link] : kin.joint[j.link];
    double u, v;
    if (shot.camera.project(p, &u, &v) && shot.camera.in_image(u, v)) out[j.landmark] = {u, v};
  }
  return out;
}

// Scores one frame's landmarks; a frame counts as swapped when trading every left point for its
// right one fits the truth better.
void score_frame(const kagami::LandmarkFrame& f, const std::map<int, Eigen::Vector2d>& truth,
                 ClipResult& r) {
  double straight = 0, swapped = 0;
  for (const Column& c : kColumns) {
    const auto l = truth.find(c.left), rt = truth.find(c.right);
    const Eigen::Vector2d pl = f.points[c.left].image.head<2>();
    const Eigen::Vector2d pr = f.points[c.right].image.head<2>();
    if (l != truth.end()) r.errors[c.name].push_back((pl - l->second).norm());
    if (rt != truth.end()) r.errors[c.name].push_back((pr - rt->second).norm());
    if (l != truth.end() && rt != truth.end()) {
      straight += (pl - l->second).norm() + (pr - rt->second).norm();
      swapped += (pr - l->second).norm() + (pl - rt->second).norm();
    }
  }
  if (swapped < straight) ++r.swapped_frames;
}

ClipResult bench_clip(const std::string& dir, const kagami::LandmarkOptions& options) {
  const kagami::Shot shot = kagami::load_shot(dir + "/shot.json");
  const kagami::Motion truth =
      kagami::motion_from_json(shot.body, kagami::read_json_file(dir + "/truth.json"),
                               dir + "/truth.json");
  const kagami::Landmarks lm = kagami::run_landmarks(shot, options);
  const std::vector<kagami::LandmarkJoint> joints = kagami::landmark_joints(shot.body);
  ClipResult r;
  r.name = std::filesystem::path(dir).filename().string();
  r.frames = static_cast<int>(lm.frames.size());
  r.fps = lm.report["frames_per_second"].get<double>();
  r.mean_score = lm.report["mean_score"].get<double>();
  r.detector_frames = lm.report["sources"]["detector"].get<int>();
  for (const kagami::LandmarkFrame& f : lm.frames) {
    const kagami::MotionFrame* t = truth.find(f.frame);
    if (!t || f.points.empty()) continue;
    ++r.person_frames;
    score_frame(f, true_points(shot, joints, t->pose), r);
  }
  for (const auto& e : r.errors) r.all.insert(r.all.end(), e.second.begin(), e.second.end());
  return r;
}

void print_table(const std::vector<ClipResult>& results, const kagami::LandmarkOptions& options) {
  char date[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
  std::printf("model %s, %s, threads %s\n\n", options.variant.c_str(), date,
              options.threads > 0 ? std::to_string(options.threads).c_str() : "OpenCV's");
  std::printf("| clip | frames | person | detector | mean score | swapped |");
  for (const Column& c : kColumns) std::printf(" %s |", c.name);
  std::printf(" mean px | median px | frames/s |\n|---|---|---|---|---|---|");
  for (size_t i = 0; i < std::size(kColumns); ++i) std::printf("---|");
  std::printf("---|---|---|\n");
  for (const ClipResult& r : results) {
    std::printf("| %s | %d | %d | %d | %.3f | %d |", r.name.c_str(), r.frames, r.person_frames,
                r.detector_frames, r.mean_score, r.swapped_frames);
    for (const Column& c : kColumns) {
      const auto e = r.errors.find(c.name);
      std::printf(" %.1f |", e == r.errors.end() ? NAN : mean(e->second));
    }
    std::printf(" %.1f | %.1f | %.1f |\n", mean(r.all), median(r.all), r.fps);
  }
}

}  // namespace

int main(int argc, char** argv) {
  kagami::LandmarkOptions options;
  std::vector<std::string> clips;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--model" || a == "--models" || a == "--threads") && i + 1 < argc) {
      const std::string v = argv[++i];
      if (a == "--model") options.variant = v;
      if (a == "--models") options.models_dir = v;
      if (a == "--threads") options.threads = std::stoi(v);
    } else if (a == "-h" || a == "--help" || a[0] == '-') {
      std::fprintf(a[0] == '-' && a != "-h" && a != "--help" ? stderr : stdout,
                   "usage: kagami-landmarks-bench CLIP_DIR... [--model lite|full|heavy]\n"
                   "                              [--models DIR] [--threads N]\n"
                   "Each CLIP_DIR holds shot.json and truth.json. Prints a markdown table.\n");
      return a == "-h" || a == "--help" ? 0 : 2;
    } else {
      clips.push_back(a);
    }
  }
  if (clips.empty()) {
    std::fprintf(stderr, "kagami-landmarks-bench: no clip folder given (see --help)\n");
    return 2;
  }
  std::vector<ClipResult> results;
  try {
    for (const std::string& clip : clips) {
      std::fprintf(stderr, "%s\n", clip.c_str());
      results.push_back(bench_clip(clip, options));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  print_table(results, options);
  return 0;
}
