// What a solve is about and never changes while it runs (Pinocchio's Model): the shot, its body,
// the settings, the surface points, the tree's levels, the reduced bodies of the torque term, the
// key set and the keyframe spline's own motion. Built once by make_solve_model.
#pragma once

#include <array>
#include <utility>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/shot.hpp"
#include "kagami/spline.hpp"
#include "solve/photometric.hpp"
#include "solve/spline_blocks.hpp"
#include "solve/torque.hpp"

namespace kagami {

// A link's joint torque depends only on its ancestors' and its subtree's motion: per link, the body
// reduced to those links (the root keeps the whole body, without gravity: its wrench is penalised
// for the effort of the motion, not for carrying the body's weight).
struct TorqueModel {
  Model model;
  std::vector<int> links;  // original index of each reduced link
  int link = 0;            // the link itself in the reduced model
};

// A leaf link that touches the floor at some keyframe, with the lowest height its joint and its tip
// reach at the keys.
struct FloorEnd {
  int link = 0;
  std::array<double, 2> low;
};

struct SolveModel {
  SolveModel(const Shot& shot, const SolverSettings& settings)
      : shot(shot), body(shot.body), settings(settings) {}
  const Shot& shot;
  const Model& body;
  SolverSettings settings;
  int begin = 0, end = 0;                         // the frames solved, inclusive
  std::vector<int> key_frames;                    // in order
  MotionSpline keyframe_spline;                   // the artist's keys interpolated
  Spline initial;                                 // the solver's spline before any fit
  std::vector<Kinematics> initial_kin;            // per frame, of `initial`
  std::vector<std::vector<SurfacePoint>> points;  // per link
  std::vector<int> point_offset;                  // first index of each link's points
  std::vector<TorqueScale> torque_scales;
  std::vector<TorqueModel> torque_models;
  std::vector<std::vector<int>> levels;  // the links solved at each tree level
  std::vector<int> pyramid;              // the pyramid levels fitted, coarse to fine
  std::vector<FloorEnd> floor_ends;
  std::vector<char> on_floor;           // per link: a floor end
  std::vector<char> carries_floor_end;  // per link: a floor end is it or below it
  std::vector<char> trunk;  // per link: its subtree holds two or more leaves (not a limb)

  int frames() const { return end - begin + 1; }
  int point_count() const { return point_offset.back(); }
  bool is_key(int f) const;
  // The optical flow is computed for the point tracks and the frame-to-frame flow term.
  bool uses_flow() const { return settings.tracks > 0 || settings.flow > 0; }
  bool retracking() const {
    return settings.retrack && settings.joint_iterations > 0 && uses_flow();
  }
  // The paper's level-by-level pass runs unless max_iterations is 0.
  bool level_pass() const { return settings.max_iterations > 0; }
  // The pyramid level of the flow: track_pyramid, or coarser until the image is at most
  // track_max_width wide (with the default 1000: 640 stays, 1280 -> 640, 1920 -> 960).
  int track_level() const;
  // The background pull's masks' level: the first at most 500 px wide (640: half size; 1920: a
  // quarter), which keeps the colour images they are made from small on long HD shots.
  int pull_level() const;
  // The finest level colour images are kept at (-1: none): the silhouette's and the pull's.
  int colour_level() const;
  // The frames strictly between the first and the last key that are not keys themselves.
  std::vector<int> frames_between_keys() const;
  // Points carried by link l at its level, each as (owner link, point index): its own and
  // (subtree_points) its descendants', these thinned evenly to at most carried_points.
  std::vector<std::pair<int, int>> carried_points(int l) const;
  // The keyframes whose images anchor frame f, with weights: the nearest one (anchor_keys 1, weight
  // 1), or the nearest before and after (anchor_keys 2, weights falling linearly from 1 at the key
  // to 0 at the other key).
  std::vector<std::pair<int, double>> anchors_of(int f) const;
};

SolveModel make_solve_model(const Shot& shot, const SolverSettings& settings);

// The pose of a TorqueModel's links from a pose of the whole body.
Pose reduced_pose(const TorqueModel& tm, const Pose& pose);

}  // namespace kagami
