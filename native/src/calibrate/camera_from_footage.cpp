// Camera from the person, from the footage: the landmark pass over a range of frames (or a
// landmarks file of the same footage), the frames with an upright person, the fit, and the
// kagami-camera/1 document.
#include <filesystem>

#include "kagami/calibrate.hpp"
#include "kagami/footage.hpp"
#include "kagami/shot.hpp"
#include "kagami/version.hpp"

namespace kagami {

namespace {

std::string frame_range(int a, int b) {
  return "[" + std::to_string(a) + ", " + std::to_string(b) + "]";
}

// The footage as a shot without keys or camera: what the landmark pass and its file's identity
// read (its camera only carries the frame size).
Shot footage_shot(const CameraFromFootageOptions& o, int* width, int* height) {
  if (o.footage.empty()) throw FootageError("no footage given");
  Shot shot;
  shot.footage_path = std::filesystem::absolute(o.footage).lexically_normal().string();
  shot.path = shot.footage_path;
  shot.first_frame = o.first_frame;
  const FootageInfo info = probe_footage(shot.footage_path, o.first_frame, "footage");
  const int last = o.first_frame + info.image_count - 1;
  if (info.image_count < 1) throw FootageError(shot.footage_path + ": holds no images");
  shot.frame_begin = o.frame_end < o.frame_begin ? o.first_frame : o.frame_begin;
  shot.frame_end = o.frame_end < o.frame_begin ? last : o.frame_end;
  if (shot.frame_begin < o.first_frame || shot.frame_end > last) {
    throw CalibrationError("frames " + frame_range(shot.frame_begin, shot.frame_end) +
                           ": the footage holds frames " + frame_range(o.first_frame, last) +
                           " (its first image is frame " + std::to_string(o.first_frame) + ")");
  }
  shot.camera.width = *width = info.width;
  shot.camera.height = *height = info.height;
  shot.body = default_body(1.75, 70);
  return shot;
}

// Why a landmarks file does not serve this footage and range; empty when it does.
std::string landmarks_misfit(const Landmarks& l, const Shot& shot, const std::string& where) {
  const FootageIdentity now = footage_identity(shot);
  if (l.footage.path != now.path) {
    return where + ": made from the footage '" + l.footage.path + "', not '" + now.path + "'";
  }
  if (l.footage.bytes != now.bytes || l.footage.mtime_ns != now.mtime_ns ||
      l.footage.width != now.width || l.footage.height != now.height) {
    return where + ": the footage '" + now.path + "' changed since the landmarks were made";
  }
  if (l.frame_begin > shot.frame_begin || l.frame_end < shot.frame_end) {
    return where + ": covers frames " + frame_range(l.frame_begin, l.frame_end) + ", not " +
           frame_range(shot.frame_begin, shot.frame_end);
  }
  return "";
}

// The landmarks of the range: the file's when it fits, else a pass (written to the file).
Landmarks range_landmarks(const CameraFromFootageOptions& o, const Shot& shot, bool* reused) {
  *reused = false;
  const std::string& path = o.landmarks;
  if (!path.empty() && std::filesystem::exists(path)) {
    std::string problem;
    try {
      Landmarks l = read_landmarks(path);
      problem = landmarks_misfit(l, shot, path);
      if (problem.empty()) {
        *reused = true;
        return l;
      }
    } catch (const LandmarksError& e) {
      problem = e.what();
    }
    if (!o.remake_stale) throw LandmarksError(problem);
  }
  Landmarks l = run_landmarks(shot, o.landmark_options);
  if (!path.empty()) write_landmarks(path, l);
  return l;
}

std::string breakdown(const PersonSelection& s) {
  std::string out;
  auto add = [&](int n, const char* what) {
    if (n == 0) return;
    out += (out.empty() ? "" : ", ") + std::to_string(n) + " " + what;
  };
  add(s.no_person, "without a confident person");
  add(s.cut_off, "with the head or feet out of the image");
  add(s.not_upright, "not standing upright");
  return out;
}

nlohmann::json parameters_json(const CameraParameters& p) {
  return {{"focal_px", p.focal_px},
          {"pitch_deg", p.pitch_deg},
          {"roll_deg", p.roll_deg},
          {"height_m", p.height_m}};
}

}  // namespace

CameraFromFootage camera_from_footage(const CameraFromFootageOptions& o) {
  CameraFromFootage run;
  const Shot shot = footage_shot(o, &run.width, &run.height);
  run.footage = shot.footage_path;
  run.frame_begin = shot.frame_begin;
  run.frame_end = shot.frame_end;
  const Landmarks landmarks = range_landmarks(o, shot, &run.landmarks_reused);
  if (!run.landmarks_reused) run.landmarks_report = landmarks.report;
  run.selection = person_frames(landmarks, run.width, run.height, shot.frame_begin, shot.frame_end);
  const int need = std::max(o.camera.min_frames, 3);
  if (static_cast<int>(run.selection.frames.size()) < need) {
    throw CalibrationError("only " + std::to_string(run.selection.frames.size()) + " of the " +
                           std::to_string(run.selection.total) + " frames " +
                           frame_range(shot.frame_begin, shot.frame_end) +
                           " show one upright person with head and feet in view, at least " +
                           std::to_string(need) + " are needed (" + breakdown(run.selection) + ")");
  }
  CameraFromPersonOptions camera = o.camera;
  if (!camera.cancel) camera.cancel = o.landmark_options.cancel;
  run.result = camera_from_person(run.selection.frames, run.width, run.height, camera);
  return run;
}

nlohmann::json camera_from_person_to_json(const CameraFromFootage& run,
                                          const CameraFromPersonOptions& o) {
  const CameraFromPerson& r = run.result;
  nlohmann::json track = nlohmann::json::array();
  int inliers = 0;
  for (size_t i = 0; i < r.frames.size(); ++i) {
    track.push_back({{"frame", r.frames[i]},
                     {"ground", {r.ground[i].x(), r.ground[i].y()}},
                     {"inlier", bool(r.inlier[i])}});
    inliers += r.inlier[i];
  }
  const PersonSelection& s = run.selection;
  return {{"format", "kagami-camera/1"},
          {"camera", camera_to_json(r.camera)},
          {"footage", run.footage},
          {"frames", {run.frame_begin, run.frame_end}},
          {"person",
           {{"height_m", o.height_m},
            {"shoulders_fraction", o.heights.shoulders},
            {"feet_fraction", o.heights.feet},
            {"shoulders_spread_m", o.heights.spread_m}}},
          {"estimate", parameters_json(r.estimate)},
          {"sd", parameters_json(r.sd)},
          {"focal_fixed", r.focal_fixed},
          {"report",
           {{"frames_looked_at", s.total},
            {"frames_used", r.frames.size()},
            {"inliers", inliers},
            {"no_person", s.no_person},
            {"cut_off", s.cut_off},
            {"not_upright", s.not_upright},
            {"rms_px", r.rms_px},
            {"depth_change", r.depth_change},
            {"landmarks_reused", run.landmarks_reused},
            {"version", version()}}},
          {"track", track}};
}

}  // namespace kagami
