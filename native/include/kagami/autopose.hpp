// Auto Pose: a rig pose fitted to one frame's body landmarks, proposed to the artist as a key.
// The image points place the joints; the network's world landmarks say which limb is nearer and
// how the body is turned; the body's own dimensions are kept; a pose from the neighbouring keys,
// when there is one, decides which way the person faces and holds what the landmarks do not see.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/pose.hpp"

namespace kagami {


// One frame of the network's output: image landmarks (footage pixels) and world landmarks
// (metres, hip-centred, camera-aligned axes: x right, y down, z away from the camera).
struct LandmarkObservation {
  bool found = false;
  double score = 0;
  std::array<Eigen::Vector2d, kLandmarkCount> pixel;
  std::array<Eigen::Vector3d, kLandmarkCount> world;
  std::array<double, kLandmarkCount> visibility{}, presence{};
  bool has_world = false;
};

// A kagami-landmarks/1 frame as an observation (no person: found false).
LandmarkObservation landmark_observation(const LandmarkFrame& frame);

struct PoseFitOptions {
  double min_visibility = 0.5;  // visibility x presence below it: the landmark is not used
  double pixel_sigma = 4.0;     // px: the image landmarks' expected error
  double world_sigma = 0.06;    // m: the world landmarks' (they jitter several cm)
  double prior_weight = 3.0;    // pull towards `prior` per quaternion component (0 = none)
  double prior_position_sigma = 0.03;  // m: the root's pull towards the prior's (0 = none)
  double rest_weight = 0.05;    // pull of every joint towards its rest rotation
  // The body's lowest point (joints and far ends) held at the floor, z = floor_z (the world's
  // floor, DESIGN.md): a foot on the floor fixes the body's distance along the camera's rays.
  double floor_sigma = 0.03;  // m; 0 = no floor
  double floor_z = 0;
  int max_iterations = 100;
};

struct PoseFitResult {
  Pose pose;
  int landmarks_used = 0;
  double rms_px = 0;     // image landmarks' RMS distance from the fitted rig's points
  bool swapped = false;  // the network's left and right were taken the other way round
  double cost = 0;       // the fit's final objective (Ceres' cost)
  std::vector<std::string> notes;
};

struct PoseFitError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Fits `model` to `obs` seen by `camera`. `prior` (may be null) is the pose the neighbouring keys
// give at this frame: the fit starts from it and is pulled towards it, and it is made with the
// landmarks' left and right as given and swapped, the one that fits better (prior included)
// kept: the keys decide which way the person faces. Throws PoseFitError
// when the frame has no person or too few usable landmarks (one message saying which).
PoseFitResult fit_pose_to_landmarks(const Model& model, const Camera& camera,
                                    const LandmarkObservation& obs, const Pose* prior,
                                    const PoseFitOptions& options = PoseFitOptions{});

}  // namespace kagami
