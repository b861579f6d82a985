// Body landmarks as image targets for the solve: which point of which link a BlazePose landmark
// stands for, how far the network's point sits from the rig's (measured at the keys, where the
// pose is the artist's), and which of a frame's landmarks to trust (left/right swaps and outliers
// caught against the keyframe spline).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "kagami/autopose.hpp"
#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/kinematics.hpp"

namespace kagami {

// A landmark tied to a point of a link: a joint, a far end, the middle of the head, or for the
// shoulders and hips the limb's joint as a point of the trunk. `base` is that point in the
// link's frame.
struct LandmarkBinding {
  int landmark = -1;
  int link = -1;
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
  int mirror = -1;  // the landmark of the other side (-1: none, e.g. the nose)
};

// The bindings a body allows, found by the default body's link names (upperarm_l, forearm_l,
// hand_l, thigh_l, shin_l, foot_l, their _r twins, head). `unbound` receives, for each landmark
// group the body cannot take, one line naming it and the link it lacks.
std::vector<LandmarkBinding> bind_landmarks(const Model& model, std::vector<std::string>* unbound);

struct LandmarkTargetOptions {
  double min_visibility = 0.5;  // landmarks below it (visibility x presence) are not used
  double min_score = 0.5;       // frames whose pose-present score is below it are not used
  // A landmark farther than this share of the person's image height from where the keyframe
  // spline (with its swap fixed) puts it is an outlier.
  double outlier_share = 0.25;
  // A side's landmarks are taken as swapped when the swapped assignment is this much closer (in
  // summed capped distance) than the direct one.
  double swap_ratio = 0.7;
  double max_offset_m = 0.15;  // a key's offset longer than this is not trusted
  int offset_frames = 0;       // a key's offset: the mean over it and this many frames each side
  // Each landmark's pixel track smoothed by a local line fit over this many frames each side
  // (0: as the network gives it), against its frame-to-frame scatter.
  int smooth_frames = 0;
  bool limbs_only = false;  // no targets on the trunk and head (shoulders, hips, face)
};

// A target: the point `point` (link frame) of `link` should project to (u, v), with `weight`
// (visibility x presence x score, 0-1).
struct LandmarkTarget {
  int landmark = -1;
  int link = -1;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  double u = 0, v = 0, weight = 0;
  double height_px = 0;  // the person's image height at the frame (the keyframe spline's)
};

struct LandmarkTargetStats {
  int frames_used = 0;    // frames with any target
  int swapped_sides = 0;  // (frame, side group) assignments swapped back
  int outliers = 0;       // landmarks dropped as outliers
  int key_offsets = 0;    // (key, landmark) offsets measured
};

// The frames' landmark pixels, each landmark's track fitted by a weighted line over `half`
// frames each side (weights: visibility x presence of the usable frames).
std::vector<LandmarkObservation> smoothed_landmarks(const std::vector<LandmarkObservation>& frames,
                                                   int half, const LandmarkTargetOptions& options);

// Targets per frame of the range. `spline[fi]` is the keyframe spline's pose at frame index fi
// (the prediction the swaps and outliers are judged against), `is_key[fi]` marks the keys (their
// poses are the artist's: offsets are measured there), `frames[fi]` the landmarks.
std::vector<std::vector<LandmarkTarget>> landmark_targets(
    const Model& model, const Camera& camera, const std::vector<LandmarkBinding>& bindings,
    const std::vector<Kinematics>& spline, const std::vector<char>& is_key,
    const std::vector<LandmarkObservation>& frames, const LandmarkTargetOptions& options,
    LandmarkTargetStats* stats = nullptr);

// The world position of a binding's point under `kin`.
Eigen::Vector3d binding_point(const Kinematics& kin, int link, const Eigen::Vector3d& point);

}  // namespace kagami
