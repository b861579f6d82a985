// What changes while a solve runs (Pinocchio's Data): the spline's parameters, the footage and the
// images of the fitted level, the per-frame views of the current motion, the point tracks and the
// progress. Everything a problem builder reads besides the SolveModel.
#pragma once

#include <string>
#include <vector>

#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/pose.hpp"
#include "solve/evidence.hpp"
#include "solve/landmark_evidence.hpp"
#include "solve/model.hpp"
#include "solve/photometric.hpp"
#include "solve/progress.hpp"
#include "solve/spline_blocks.hpp"
#include "solve/tracks.hpp"
#include "solve/unseen.hpp"

namespace kagami {

// Per frame: the pose, its kinematics and the link-id z-buffer at the fitted pyramid level.
struct FrameView {
  Pose pose;
  Kinematics kin;
  LinkIdBuffer ids;
};

struct SolveData {
  SolveData(const SolveModel& m, const SolveOptions& options)
      : spline(m.initial),
        progress(options, m.uses_flow()),
        landmarks_path(options.landmarks_path),
        models_dir(options.models_dir) {}

  Spline spline;  // its blocks are the problems' parameters: never reallocated
  Footage footage;
  FittedImages fitted;               // of the pyramid level being fitted
  std::vector<FrameView> views;      // of the current spline, on fitted.camera
  PointTracks tracks;                // empty unless tracks or flow are on
  BackgroundPull pull;               // made once, when the pull first needs it
  std::vector<UnseenAtKeys> unseen;  // at the last joint refinement's start, if known
  bool unseen_known = false;
  Progress progress;
  const std::string landmarks_path, models_dir;  // the landmark term's file and networks
  LandmarkEvidence landmarks;                    // empty unless landmarks > 0
  const Landmarks* given_landmarks = nullptr;    // a window's: the whole range's, read once

  const Camera& camera() const { return fitted.camera; }
};

// The views of every frame from the current spline.
void compute_views(const SolveModel& m, SolveData& d);
// Where link l's parent puts it at frame index fi (the current views), with the camera.
LinkBase link_base_at(const SolveModel& m, const SolveData& d, int l, int fi);
// The background pull's masks, made on first use (a retrack runs the joint refinement twice: they
// depend on the footage alone).
const BackgroundPull& background_pull(const SolveModel& m, SolveData& d);

}  // namespace kagami
