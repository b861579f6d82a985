// The solver's settings (the shot's "solver" block): every key is one row of the settings table
// in settings.cpp (key, member, validation, default, paper value, one-line doc), from which the
// parser, the JSON writer, both presets and the docs check all come.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/spline.hpp"

namespace kagami {

struct ShotError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A mode is a preset: "paper" is the paper-faithful configuration (METHOD.md §4), "default"
// Kagami's best configuration on the benchmark; keys in a block override the preset. What each
// member means, its default and its paper value: the settings table (solver_setting_docs()).
struct SolverSettings {
  SolverSettings();  // the "default" preset
  std::string mode;
  TangentRule tangents;
  double alpha, beta, anchor;
  double foreground, foreground_tau, foreground_blur;
  double tracks, track_sigma, track_halflife, track_consistency, track_consistency_relative;
  int track_pyramid;
  int track_finest_scale;  // -1: "auto"
  double track_auto_height, track_key_check;
  int track_max_width;
  double track_smoothness, track_blur;
  double flow, flow_sigma;
  double background_pull, background_pull_min, background_pull_reach;
  bool background_pull_legs;
  double background_pull_share;
  double landmarks, landmark_sigma, landmark_min_visibility, landmark_dead_zone, landmark_track_cover;
  int landmark_offset_frames, landmark_smooth_frames;
  bool landmark_limbs_only;
  double silhouette, silhouette_tau, silhouette_sigma, silhouette_reach;
  int silhouette_stride;
  double pose_prior, pose_prior_spread;
  double depth_prior;
  bool depth_prior_trunk, depth_prior_root_only;
  double depth_prior_limbs;
  int anchor_keys;
  double tukey_sigma;
  bool subtree_points;
  int carried_points;
  int knot_spacing;  // -1: "auto"
  int sweeps;
  bool retrack;
  int joint_iterations;
  int window_frames;  // 0: the whole range at once
  double still, still_speed;
  bool still_floor_only;
  double still_reach, floor, floor_reach;
  bool joint_anchor;
  std::vector<int> pyramid;
  int min_pyramid_width, points_per_link, max_iterations;
  double blur, min_facing;
  int threads;
  double quaternion_norm;
};

// One row of the settings table as the docs describe it.
struct SolverSettingDoc {
  std::string key;
  nlohmann::json default_value, paper_value;
  std::string doc;
};
// Every row of the settings table, in its order.
std::vector<SolverSettingDoc> solver_setting_docs();

// The frames between free knots for footage at `fps`: knot_spacing, or for "auto" 0.15 s.
int knot_spacing_frames(const SolverSettings& s, double fps);

// The preset of a mode ("default" or "paper"); throws ShotError naming `where` otherwise.
SolverSettings settings_for_mode(const std::string& mode, const std::string& where = "mode");
// Applies a "solver" block on top of `settings`: unknown keys and bad values are errors
// ("shot.json: solver.sweeps: must be an integer >= 1"). A "mode" key is applied first.
void apply_solver_block(SolverSettings& settings, const nlohmann::json& block,
                        const std::string& where);
// Every setting, by key, as the solver block writes it (a block that reads back the same).
nlohmann::json settings_to_json(const SolverSettings& settings);
// Throws ShotError when a term only the level-by-level pass fits is on without that pass;
// `overrides` (named `override_where`) is the block merged over `where`'s, and the message
// names the one the offending key or max_iterations came from.
void check_level_pass_terms(const SolverSettings& s, const std::string& where,
                            const nlohmann::json& overrides = nlohmann::json::object(),
                            const std::string& override_where = "");

}  // namespace kagami
