#include "solve/landmark_evidence.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "kagami/autopose.hpp"
#include "kagami/landmarks.hpp"
#include "solve/progress.hpp"

namespace kagami {

Landmarks shot_landmarks(const Shot& shot, const std::string& path, const std::string& models_dir,
                         const Progress& progress, bool* made) {
  const LandmarkModels models = find_landmark_models(models_dir, "full");
  if (!path.empty() && std::ifstream(path).good()) {
    try {
      *made = false;
      return read_fresh_landmarks(path, shot, models);
    } catch (const LandmarksError&) {  // stale, or not a landmarks file: made again
    }
  }
  *made = true;
  LandmarkOptions o;
  o.models_dir = models_dir;
  o.cancel = progress.cancel_flag();
  o.progress = [&](const LandmarkProgress& p) {
    progress.report("landmarks", -1, -1, -1, -1, 0, 0.05 * p.fraction);
  };
  Landmarks lm = run_landmarks(shot, o);
  if (!path.empty()) {
    const std::filesystem::path folder = std::filesystem::path(path).parent_path();
    if (!folder.empty()) std::filesystem::create_directories(folder);
    write_landmarks(path, lm);
  }
  return lm;
}

LandmarkEvidence landmark_evidence(const SolveModel& m, const std::string& landmarks_path,
                                   const std::string& models_dir, const Progress& progress,
                                   const Landmarks* given) {
  LandmarkEvidence e;
  if (!(m.settings.landmarks > 0)) return e;
  const auto start = std::chrono::steady_clock::now();
  Landmarks read;
  if (!given) read = shot_landmarks(m.shot, landmarks_path, models_dir, progress, &e.made);
  const Landmarks& lm = given ? *given : read;
  const int frames = m.frames();
  std::vector<LandmarkObservation> obs(frames);
  std::vector<char> is_key(frames, 0);
  for (int fi = 0; fi < frames; ++fi) {
    if (const LandmarkFrame* f = lm.find(m.begin + fi)) obs[fi] = landmark_observation(*f);
    is_key[fi] = m.is_key(m.begin + fi);
  }
  LandmarkTargetOptions to;
  to.min_visibility = m.settings.landmark_min_visibility;
  to.offset_frames = m.settings.landmark_offset_frames;
  to.smooth_frames = m.settings.landmark_smooth_frames;
  to.limbs_only = m.settings.landmark_limbs_only;
  e.targets = landmark_targets(m.body, m.shot.camera, bind_landmarks(m.body, &e.unbound),
                               m.initial_kin, is_key, smoothed_landmarks(obs, to.smooth_frames, to), to,
                               &e.stats);
  e.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return e;
}

std::vector<double> landmark_agreement(const SolveModel& m, const LandmarkEvidence& e,
                                       const std::vector<Kinematics>& poses) {
  std::vector<double> out;
  for (size_t fi = 0; fi < e.targets.size() && fi < poses.size(); ++fi) {
    double sum = 0;
    int n = 0;
    for (const LandmarkTarget& t : e.targets[fi]) {
      double u, v;
      if (!m.shot.camera.project(binding_point(poses[fi], t.link, t.point), &u, &v)) continue;
      sum += std::hypot(u - t.u, v - t.v);
      ++n;
    }
    out.push_back(n ? sum / n : std::numeric_limits<double>::quiet_NaN());
  }
  return out;
}

}  // namespace kagami
