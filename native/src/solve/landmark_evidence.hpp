// The body landmarks as evidence for the solve (setting landmarks > 0): the shot's
// kagami-landmarks/1 file, read when fresh and made (and written) when not, turned into image
// targets for the rig's points (solve/landmark_targets.hpp).
#pragma once

#include <string>
#include <vector>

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

// Reads or makes the landmarks of the shot (landmarks_path: the file, empty for none; models_dir:
// the networks, empty for the default) and their targets on the keyframe spline's poses.
LandmarkEvidence landmark_evidence(const SolveModel& m, const std::string& landmarks_path,
                                   const std::string& models_dir, const Progress& progress);

// Per frame, the mean distance (full-resolution px) between the targets and where the views'
// poses put their points; NaN where a frame has none.
std::vector<double> landmark_agreement(const SolveModel& m, const LandmarkEvidence& e,
                                       const std::vector<Kinematics>& poses);

}  // namespace kagami
