// The body landmarks as evidence for the solve (setting landmarks > 0): the shot's
// kagami-landmarks/1 file, read when fresh and made (and written) when not, turned into image
// targets for the rig's points (solve/landmark_targets.hpp).
#pragma once

#include <string>
#include <vector>

#include "kagami/landmarks.hpp"
#include "solve/landmark_targets.hpp"
#include "solve/model.hpp"

namespace kagami {

class Progress;

struct LandmarkEvidence {
  std::vector<std::vector<LandmarkTarget>> targets;  // per frame index of the range
  LandmarkTargetStats stats;
  std::vector<std::string> unbound;  // landmarks the body has no link for
  bool made = false;                 // the pass ran (no fresh file)
  double seconds = 0;
  bool empty() const { return targets.empty(); }
};

// The shot's landmarks: the file at `path` when it is there and fresh for the shot and the
// models, else the pass over the shot's range, written there (path empty: not written).
// `made` says which.
Landmarks shot_landmarks(const Shot& shot, const std::string& path, const std::string& models_dir,
                         const Progress& progress, bool* made);

// The landmarks' targets on the keyframe spline's poses: of `given` (a window's part of the whole
// range's landmarks, already read), else of shot_landmarks(m.shot, landmarks_path, models_dir).
LandmarkEvidence landmark_evidence(const SolveModel& m, const std::string& landmarks_path,
                                   const std::string& models_dir, const Progress& progress,
                                   const Landmarks* given = nullptr);

// Per frame, the mean distance (full-resolution px) between the targets and where the views'
// poses put their points; NaN where a frame has none.
std::vector<double> landmark_agreement(const SolveModel& m, const LandmarkEvidence& e,
                                       const std::vector<Kinematics>& poses);

}  // namespace kagami
