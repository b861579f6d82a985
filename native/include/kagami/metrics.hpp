// Scores a motion against the truth as DESIGN.md measures it: MPJPE (mm), 2-D error through the
// shot's camera (px) and jitter (mm/frame^2), over non-keyframe frames, overall and per link; and
// the depth error (mm along the camera's viewing axis).
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace kagami {

struct LinkScore {
  std::string name;
  double mpjpe_mm = 0, error_2d_px = 0, jitter_mm = 0, depth_mm = 0;
};

struct Score {
  double mpjpe_mm = 0;     // mean |p_solved - p_true| over scored frames and links
  double error_2d_px = 0;  // same, projected through the camera (points in front of it)
  double jitter_mm = 0;    // mean |a_solved - a_true|, a = p[f+1] - 2 p[f] + p[f-1]
  double depth_mm = 0;     // mean |error along the camera's viewing axis|: the part of the MPJPE
                           // that one camera hardly sees (Kagami's addition)
  // Where the whole body is against how it is posed (Kagami's addition): a frame's offset is
  // the mean of its joints' errors, the whole body's misplacement.
  double offset_mm = 0;        // mean |offset| over scored frames
  double offset_depth_mm = 0;  // mean |offset along the camera's viewing axis|
  double pose_mm = 0;          // the MPJPE with each frame's offset taken off: the pose's error
  int frames = 0;              // scored (non-keyframe) frames
  int jitter_frames = 0;   // scored frames whose two neighbours are in both motions
  std::vector<LinkScore> links;
};

struct ScoreError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Scores `solved` against `truth` on the frames both hold, leaving out `keyframes`.
// Throws ScoreError when no frame is left to score.
Score score_motion(const Model& model, const Camera& camera, const std::set<int>& keyframes,
                   const Motion& truth, const Motion& solved);

// The shot as a kagami-shot/1 document keyed from `truth` every `every` frames of its range, the
// last frame included (how the benchmark keys a rendered clip). Throws ScoreError naming a frame
// the truth lacks.
nlohmann::json shot_keyed_from_truth(const Shot& shot, const Motion& truth, int every);

nlohmann::json score_to_json(const Score& score);
std::string score_table(const Score& score);  // a table for people

}  // namespace kagami
