// kagami-camera-bench: camera from the person on rendered clips whose camera is known: per clip
// the focal length (% off), camera height (cm off), pitch and roll (degrees off) of the camera
// recovered from the footage and the standing height of the shot's body, beside the spread the
// estimate reports. A benchmark: it asserts nothing.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "kagami/calibrate.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace fs = std::filesystem;

namespace {

void usage(FILE* out) {
  std::fprintf(out,
               "usage: kagami-camera-bench CLIP_DIR... [--work DIR] [--keyed] [--model M]\n"
               "                           [--models DIR] [--out-cameras]\n"
               "Each CLIP_DIR holds shot.json (its camera is the truth) and its footage. The\n"
               "person's height is the standing height of the shot's body.\n"
               "  --work    where the landmarks are kept between runs (default: none kept)\n"
               "  --keyed   landmarks cropped from the shot's keys (default: the detector and\n"
               "            the previous frame only, as for footage without a shot)\n"
               "  --known-focal  give the shot's true focal length (then held fixed)\n"
               "  --out-cameras  also write WORK/CLIP.camera.json\n"
               "A clip the estimate refuses is measured as well, with the refusal beside it.\n");
}

struct Row {
  std::string clip, problem;
  int frames = 0, used = 0;
  double focal_true = 0, focal = 0, focal_sd = 0;
  double height_true = 0, height = 0, height_sd = 0;
  double pitch_true = 0, pitch = 0, pitch_sd = 0;
  double roll_true = 0, roll = 0, roll_sd = 0;
  double person = 0, rms = 0, seconds = 0;
};

Row run_clip(const std::string& dir, const std::string& work, bool keyed, bool known_focal,
             const kagami::LandmarkOptions& landmark_options, bool out_cameras) {
  Row row;
  row.clip = fs::path(dir).filename().string();
  if (row.clip.empty()) row.clip = fs::path(dir).parent_path().filename().string();
  const kagami::Shot shot = kagami::load_shot(dir + "/shot.json");
  row.frames = shot.frame_end - shot.frame_begin + 1;
  row.person = kagami::standing_height(shot.body);
  row.focal_true = shot.camera.fx;
  row.height_true = shot.camera.position().z();
  kagami::camera_angles(shot.camera.world_to_camera.topLeftCorner<3, 3>(), &row.pitch_true,
                        &row.roll_true);

  kagami::CameraFromFootageOptions o;
  o.footage = shot.footage_path;
  o.first_frame = shot.first_frame;
  o.frame_begin = shot.frame_begin;
  o.frame_end = shot.frame_end;
  o.landmark_options = landmark_options;
  o.camera.height_m = row.person;
  if (known_focal) o.camera.focal_px = shot.camera.fx;
  if (!work.empty()) {
    fs::create_directories(work);
    o.landmarks = work + "/" + row.clip + (keyed ? ".keyed" : "") + ".landmarks.json";
    o.remake_stale = true;
    if (keyed && !fs::exists(o.landmarks)) {
      kagami::write_landmarks(o.landmarks, kagami::run_landmarks(shot, landmark_options));
    }
  } else if (keyed) {
    const std::string tmp = (fs::temp_directory_path() / (row.clip + ".keyed.json")).string();
    kagami::write_landmarks(tmp, kagami::run_landmarks(shot, landmark_options));
    o.landmarks = tmp;
  }
  try {
    kagami::camera_from_footage(o);
  } catch (const kagami::CalibrationError& e) {
    row.problem = e.what();
  }
  // Measured whether refused or not: without the limits on the spread.
  o.camera.max_focal_sd = o.camera.max_height_sd = o.camera.max_angle_sd = INFINITY;
  const auto start = std::chrono::steady_clock::now();
  try {
    const kagami::CameraFromFootage run = kagami::camera_from_footage(o);
    row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const kagami::CameraFromPerson& r = run.result;
    row.used = static_cast<int>(r.frames.size());
    row.focal = r.estimate.focal_px;
    row.focal_sd = r.sd.focal_px;
    row.height = r.estimate.height_m;
    row.height_sd = r.sd.height_m;
    row.pitch = r.estimate.pitch_deg;
    row.pitch_sd = r.sd.pitch_deg;
    row.roll = r.estimate.roll_deg;
    row.roll_sd = r.sd.roll_deg;
    row.rms = r.rms_px;
    if (out_cameras && !work.empty()) {
      kagami::write_json_atomically(work + "/" + row.clip + ".camera.json",
                                    kagami::camera_from_person_to_json(run, o.camera));
    }
  } catch (const kagami::CalibrationError& e) {
    row.used = -1;
  }
  return row;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> clips;
  std::string work;
  bool keyed = false, out_cameras = false, known_focal = false;
  kagami::LandmarkOptions landmark_options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else if (a == "--work" && i + 1 < argc) {
      work = argv[++i];
    } else if (a == "--model" && i + 1 < argc) {
      landmark_options.variant = argv[++i];
    } else if (a == "--models" && i + 1 < argc) {
      landmark_options.models_dir = argv[++i];
    } else if (a == "--keyed") {
      keyed = true;
    } else if (a == "--known-focal") {
      known_focal = true;
    } else if (a == "--out-cameras") {
      out_cameras = true;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "kagami-camera-bench: unknown option '%s'\n", a.c_str());
      return 2;
    } else {
      clips.push_back(a);
    }
  }
  if (clips.empty()) {
    usage(stderr);
    return 2;
  }
  std::vector<std::string> refusals;
  std::printf(
      "| clip | frames | used | person m | focal px true / found (sd) | focal %% off | "
      "height m true / found (sd) | height cm off | pitch true / found (sd) | pitch deg "
      "off | roll true / found (sd) | roll deg off | rms px | s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const std::string& clip : clips) {
    try {
      const Row r = run_clip(clip, work, keyed, known_focal, landmark_options, out_cameras);
      if (r.used < 0) {
        std::printf("| %s | %d | refused: %s |\n", r.clip.c_str(), r.frames, r.problem.c_str());
        continue;
      }
      if (!r.problem.empty()) refusals.push_back(r.clip + ": " + r.problem);
      std::printf(
          "| %s | %d | %d | %.3f | %.0f / %.0f (%.0f) | %+.1f | %.3f / %.3f (%.3f) | %+.1f | "
          "%.2f / %.2f (%.2f) | %+.2f | %.2f / %.2f (%.2f) | %+.2f | %.1f | %.1f |\n",
          r.clip.c_str(), r.frames, r.used, r.person, r.focal_true, r.focal, r.focal_sd,
          100 * (r.focal / r.focal_true - 1), r.height_true, r.height, r.height_sd,
          100 * (r.height - r.height_true), r.pitch_true, r.pitch, r.pitch_sd,
          r.pitch - r.pitch_true, r.roll_true, r.roll, r.roll_sd, r.roll - r.roll_true, r.rms,
          r.seconds);
      std::fflush(stdout);
    } catch (const std::exception& e) {
      std::printf("| %s | failed: %s |\n", clip.c_str(), e.what());
    }
  }
  if (!refusals.empty()) std::printf("\nRefused (measured without the limits on the spread):\n");
  for (const std::string& r : refusals) std::printf("- %s\n", r.c_str());
  return 0;
}
