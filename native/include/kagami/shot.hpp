// The shot file (kagami-shot/1): footage, camera, body, artist keyframes and solver settings,
// read and validated with one-line errors naming the file, the field and what is wrong.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/pose.hpp"
#include "kagami/spline.hpp"

namespace kagami {

struct ShotError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Every setting of the shot's "solver" block (docs/solver.md documents each with its default).
// A mode is a preset: "paper" is the paper-faithful configuration (METHOD.md §4), "default"
// Kagami's best configuration on the benchmark; keys in the block override the preset.
struct SolverSettings {
  std::string mode = "default";
  TangentRule tangents =
      TangentRule::CatmullRom;  // initial spline tangents ("catmull_rom"/"paper")
  double alpha = 5e-4;          // torque term weight (eq. 16); torques are divided by their
                                // link's scale (subtree weight x reach), see torque_scale
  double beta = 1.0;            // frame-to-frame photometric term weight (eq. 16)
  double anchor = 0.3;          // weight of the term tying appearance to the nearest keyframe image
  double foreground = 0.0;      // weight of the term keeping model points off the background
                                // (per-pixel median of the range); 0 = off
  double foreground_tau = 0.06;    // intensity difference to the background that counts as person
  double foreground_blur = 2.0;    // Gaussian blur of the foreground likelihood (pyramid pixels)
  double tracks = 3e-4;            // weight of the point-track term (dense optical flow chained
                                   // from the keyframes); 0 = off
  double track_sigma = 3.0;        // Cauchy scale of track residuals (full-resolution pixels)
  double track_halflife = 20.0;    // a track's weight is 1 / (1 + steps / track_halflife)
  double track_consistency = 0.5;  // forward-backward flow mismatch (pixels of the flow level)
                                   // that ends a track ...
  double track_consistency_relative = 0.4;  // ... or this share of the step's length, if more
  int track_pyramid = 0;           // pyramid level the flow is computed on (0 = full resolution)
  int track_finest_scale = -1;     // finest scale of OpenCV DIS on that level (0 = its full size);
                                   // -1 ("auto"): 0 between keys where the person is shorter
                                   // than track_auto_height, else 1
  double track_auto_height = 256;  // px of the flow's level
  double track_key_check = 0.06;   // a track that reaches the next key farther than this (times
                                   // the person's height there) from its point's pixel is
                                   // dropped; 0 = off
  int track_max_width = 1000;      // ... or the first coarser level at most this many pixels
                                   // wide (HD footage: flow at half size); 0 = no limit
  double track_smoothness = 10.0;  // smoothness weight of the flow's variational refinement
                                   // (OpenCV DIS; its own default is 20)
  double track_blur = 2.0;         // Gaussian blur (pixels of the flow level) of the images the
                                   // flow is computed on; 0 = none
  double flow = 3e-4;       // weight of the frame-to-frame optical-flow term (the tracks' flows)
  double flow_sigma = 2.0;  // Cauchy scale of flow residuals (full-resolution pixels)
  double background_pull = 3e-4;       // weight of the joint refinement's pull of arm, neck and
                                       // head points the footage shows as background to the
                                       // nearest foreground pixel the model leaves uncovered
  double background_pull_min = 0.05;   // ... when at least this share of the person's image
  double background_pull_reach = 0.1;  // height from it and at most this
  bool background_pull_legs = false;   // ... on the legs, root and trunk too
  double background_pull_share = 0.3;  // a pixel foreground in more of the range is not trusted
                                       // as background
  double silhouette = 0.0;        // weight of the term pulling the model over foreground pixels it
                                  // does not cover (foreground: differs from the median background)
  double silhouette_tau = 0.1;    // colour distance (0-1 BGR) to the background that is foreground
                                  // (the silhouette's and the background pull's masks)
  double silhouette_sigma = 2.0;  // Cauchy scale of the uncovered distance (pixels of the level)
  double silhouette_reach = 10.0;   // pixels farther than this beyond every capsule are ignored
  int silhouette_stride = 2;        // every this many pixels of the level, both ways
  double pose_prior = 1e-4;         // weight keeping each ball joint near the directions its
                                    // keyframes use: the two its keys use least (e.g. a knee's
                                    // twist) are held at the keys' mean; 0 = off
  double pose_prior_spread = 0.05;  // added to the keys' spread there (quaternion vector part)
  double depth_prior = 100.0;       // weight per m^2 keeping camera depths at the keyframe spline's
  bool depth_prior_trunk = true;    // ... and the trunk links' (subtrees of 2+ leaves) far ends
  bool depth_prior_root_only = true;  // the depth prior holds only the pelvis (root) link
  double depth_prior_limbs = 30.0;    // weight per m^2 keeping the other links' far ends at the
                                      // keyframe spline's camera depth relative to their
                                      // joints (not the legs); 0 = off
  int anchor_keys = 2;                // 1: the nearest keyframe anchors a frame; 2: both neighbours
  double tukey_sigma = 0.1;    // Tukey biweight scale on intensity differences (0-1 scale, eq. 15)
  bool subtree_points = true;  // a level's problem also sees its descendants' points (carried
                               // rigidly), so the pelvis is fitted with the whole body
  int carried_points = 96;     // at most this many descendants' points per link and level
  int knot_spacing = -1;       // extra free knots every this many frames between keys; 0 = none;
                               // -1 ("auto" in the file): 0.15 s of footage, at least 2 frames
                               // (5 at 30 fps, 2 at 15, 9 at 60)
  int sweeps = 1;              // level-by-level passes (visibility recomputed before each)
  bool retrack = false;        // a first fit (the level pass, or without one a joint
                               // refinement) on half-size tracks, then full-size tracks with
                               // their flow started from that motion's for the joint refinement
  int joint_iterations = 15;   // iterations of the joint refinement of all links after the
                               // level-by-level passes, if any (0 = none)
  double still = 30.0;         // weight per m^2 keeping a point still in space where its track
                               // stands still in the image (joint refinement); 0 = off
  double still_speed = 0.002;  // track motion scale (m/frame at the point's depth): weight
                               // exp(-(motion / still_speed)^2)
  bool still_floor_only = true;  // only the links that reach the floor at the keys (feet)
  double still_reach = 6.0;      // ... and only where the model's pixel is this close to the track
                                 // (full-resolution px) at both frames
  double floor = 0.3;            // weight per m^2 pulling the leaf links that reach the floor at
                                 // the keys (feet) to their lowest keyframe height (joint
                                 // refinement); 0 = off
  double floor_reach = 0.05;     // Tukey scale (m): ends farther above (a raised foot) are left be
  bool joint_anchor = false;     // the joint refinement also fits the keyframe-appearance anchor
  std::vector<int> pyramid = {2};  // image pyramid levels to fit on, coarse to fine (0 = full)
  int min_pyramid_width = 160;     // coarser pyramid levels than this many pixels wide are not used
  int points_per_link = 32;        // surface sample points per link cylinder
  int max_iterations = 4;   // Levenberg-Marquardt iterations per level, sweep and pyramid level
                            // of the level-by-level pass (0 = no such pass; the paper: 8)
  double blur = 2.0;        // Gaussian blur (pixels of the pyramid level) before sampling
  double min_facing = 0.3;  // a point is used when its normal faces the camera by this cosine
  int threads = 2;          // Ceres threads
  double quaternion_norm = 1e-3;  // weight keeping free quaternion knots near unit length
};

// The frames between free knots for footage at `fps`: knot_spacing, or for "auto" 0.15 s.
int knot_spacing_frames(const SolverSettings& s, double fps);

// The preset of a mode ("default" or "paper"); throws ShotError naming `where` otherwise.
SolverSettings settings_for_mode(const std::string& mode, const std::string& where = "mode");
// Applies a "solver" block on top of `settings`: unknown keys and bad values are errors
// ("shot.json: solver.sweeps: must be an integer >= 1"). A "mode" key is applied first.
void apply_solver_block(SolverSettings& settings, const nlohmann::json& block,
                        const std::string& where);
nlohmann::json settings_to_json(const SolverSettings& settings);

struct Shot {
  std::string path;                    // the shot file as given
  std::string footage_path;            // resolved against the shot file's folder
  int first_frame = 1;                 // frame number of the footage's first image
  int frame_begin = 1, frame_end = 1;  // inclusive range to solve
  double fps = 30;
  Camera camera;
  Model body;
  std::vector<Keyframe> keyframes;  // sorted by frame, at least two, inside the range
  nlohmann::json solver_block = nlohmann::json::object();  // the file's "solver" object
  SolverSettings settings;                                 // the block applied on its mode's preset
};

// Reads and validates a shot file; throws ShotError with one line "FILE: FIELD: what is wrong".
Shot load_shot(const std::string& path);
// The same from a parsed document; `path` names it in messages and anchors relative paths.
Shot shot_from_json(const nlohmann::json& document, const std::string& path);
// The settings a solve uses: `mode` (empty: the block's own or "default") as the preset, then the
// shot's solver block, then `overrides` (the same keys, e.g. from Python).
SolverSettings resolve_settings(const Shot& shot, const std::string& mode,
                                const nlohmann::json& overrides = nlohmann::json::object());
// The shot as a kagami-shot/1 document (paths as resolved), e.g. to write a re-keyed copy.
nlohmann::json shot_to_json(const Shot& shot);

}  // namespace kagami
