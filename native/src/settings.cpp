// The settings table: one row per key of the shot's "solver" block, read by the parser, the JSON
// writer and the presets alike, so that a setting is declared in one place.
#include "kagami/settings.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <variant>

#include "kagami/shot.hpp"
#include "shot_read.hpp"

namespace kagami {

namespace {

using json = nlohmann::json;
using S = SolverSettings;
using shot_read::describe;
using shot_read::finite_number;
using shot_read::whole_number;

// How a row's value is read and checked.
enum class Kind {
  Mode,         // "default" or "paper": the preset the block starts from
  Tangents,     // "catmull_rom" or "paper"
  AtLeastZero,  // a finite number >= 0
  AboveZero,    // a finite number > 0
  Share,        // a finite number in (0, 1]
  Cosine,       // a finite number in [0, 1)
  Flag,         // true or false
  Whole,        // a whole number in [lo, hi]
  AutoWhole,    // "auto" (stored as -1) or a whole number in [lo, hi]
  Spacing,      // as AutoWhole, but not 1
  Levels,       // a non-empty array of whole numbers in [lo, hi], decreasing
};

using Member = std::variant<std::string S::*, TangentRule S::*, double S::*, int S::*, bool S::*,
                            std::vector<int> S::*>;

struct Row {
  const char* key;
  Member member;
  Kind kind;
  int lo, hi;  // the range of whole numbers
  json default_value, paper_value;
  const char* doc;
};

// clang-format off
// The mode, the spline's tangents and the image terms' weights.
std::vector<Row> image_term_rows() {
  using K = Kind;
  return {
    {"mode", &S::mode, K::Mode, 0, 0, "default", "paper",
     "preset the other keys start from"},
    {"tangents", &S::tangents, K::Tangents, 0, 0, "catmull_rom", "paper",
     "initial spline tangents: Catmull-Rom on the knots, or eq. 10"},
    {"alpha", &S::alpha, K::AtLeastZero, 0, 0, 5e-4, 1e-3,
     "torque term weight (eq. 16); torques are divided by their link's scale"},
    {"beta", &S::beta, K::AtLeastZero, 0, 0, 1.0, 1.0,
     "frame-to-frame photometric term weight (eq. 16)"},
    {"anchor", &S::anchor, K::AtLeastZero, 0, 0, 0.3, 0,
     "weight of the term tying appearance to the nearest keyframe images"},
    {"foreground", &S::foreground, K::AtLeastZero, 0, 0, 0.0, 0.0,
     "weight of the term keeping model points off the background; 0 = off"},
    {"foreground_tau", &S::foreground_tau, K::AboveZero, 0, 0, 0.06, 0.06,
     "intensity difference to the background that counts as person"},
    {"foreground_blur", &S::foreground_blur, K::AtLeastZero, 0, 0, 2.0, 2.0,
     "Gaussian blur of the foreground likelihood (pyramid pixels)"},
  };
}

// The point tracks and the frame-to-frame flow.
std::vector<Row> track_rows() {
  using K = Kind;
  return {
    {"tracks", &S::tracks, K::AtLeastZero, 0, 0, 3e-4, 0,
     "weight of the point-track term (dense optical flow chained from the keys); 0 = off"},
    {"track_sigma", &S::track_sigma, K::AboveZero, 0, 0, 3.0, 3.0,
     "Cauchy scale of track residuals (full-resolution pixels)"},
    {"track_halflife", &S::track_halflife, K::AboveZero, 0, 0, 20.0, 20.0,
     "a track's weight is 1 / (1 + steps / track_halflife)"},
    {"track_consistency", &S::track_consistency, K::AboveZero, 0, 0, 0.5, 0.5,
     "forward-backward flow mismatch (pixels of the flow level) that ends a track"},
    {"track_consistency_relative", &S::track_consistency_relative, K::AtLeastZero, 0, 0, 0.4, 0.4,
     "... or this share of the step's length, if more"},
    {"track_pyramid", &S::track_pyramid, K::Whole, 0, 5, 0, 0,
     "pyramid level the flow is computed on (0 = full resolution)"},
    {"track_finest_scale", &S::track_finest_scale, K::AutoWhole, 0, 4, "auto", "auto",
     "finest scale of OpenCV DIS on the flow's level; \"auto\": by the person's height"},
    {"track_auto_height", &S::track_auto_height, K::AtLeastZero, 0, 0, 256.0, 256.0,
     "person height (px of the flow's level) under which \"auto\" takes DIS's scale 0"},
    {"track_key_check", &S::track_key_check, K::AtLeastZero, 0, 0, 0.06, 0.06,
     "a track landing farther than this times the person's height from the next key is dropped"},
    {"track_max_width", &S::track_max_width, K::Whole, 0, 100000, 1000, 1000,
     "... or the first coarser flow level at most this many pixels wide; 0 = no limit"},
    {"track_smoothness", &S::track_smoothness, K::AtLeastZero, 0, 0, 10.0, 10.0,
     "smoothness weight of the flow's variational refinement (OpenCV DIS)"},
    {"track_blur", &S::track_blur, K::AtLeastZero, 0, 0, 2.0, 2.0,
     "Gaussian blur (pixels of the flow level) of the images the flow is computed on"},
    {"flow", &S::flow, K::AtLeastZero, 0, 0, 3e-4, 0,
     "weight of the frame-to-frame optical-flow term; 0 = off"},
    {"flow_sigma", &S::flow_sigma, K::AboveZero, 0, 0, 2.0, 2.0,
     "Cauchy scale of flow residuals (full-resolution pixels)"},
  };
}

// The background pull, the silhouette and the pose and depth priors.
std::vector<Row> prior_rows() {
  using K = Kind;
  return {
    {"background_pull", &S::background_pull, K::AtLeastZero, 0, 0, 3e-4, 0,
     "weight of the joint refinement's pull of points over background to uncovered foreground"},
    {"background_pull_min", &S::background_pull_min, K::AtLeastZero, 0, 0, 0.05, 0.05,
     "... when that pixel is at least this share of the person's image height away"},
    {"background_pull_reach", &S::background_pull_reach, K::AboveZero, 0, 0, 0.1, 0.1,
     "... and at most this"},
    {"background_pull_legs", &S::background_pull_legs, K::Flag, 0, 0, false, false,
     "the pull on the legs, root and trunk too"},
    {"background_pull_share", &S::background_pull_share, K::Share, 0, 0, 0.3, 0.3,
     "a pixel foreground in more of the range is not trusted as background"},
    {"landmarks", &S::landmarks, K::AtLeastZero, 0, 0, 0.0, 0.0,
     "weight of the joint refinement's pull of the rig's joints to the body landmarks (0 = off)"},
    {"landmark_sigma", &S::landmark_sigma, K::AboveZero, 0, 0, 8.0, 8.0,
     "scale (full-resolution px) of the landmarks' Cauchy loss"},
    {"landmark_min_visibility", &S::landmark_min_visibility, K::Share, 0, 0, 0.9, 0.5,
     "landmarks whose visibility x presence is below it are not used"},
    {"landmark_dead_zone", &S::landmark_dead_zone, K::AtLeastZero, 0, 0, 0.05, 0.0,
     "share of the person's image height around a landmark where its pull is flat"},
    {"landmark_track_cover", &S::landmark_track_cover, K::AtLeastZero, 0, 0, 1.0, 0.0,
     "a landmark's weight over 1 + (tracked points of the link that moves it) / this (0: not)"},
    {"landmark_smooth_frames", &S::landmark_smooth_frames, K::Whole, 0, 30, 3, 0,
     "each landmark's track smoothed by a line fit over this many frames each side (0: not)"},
    {"landmark_limbs_only", &S::landmark_limbs_only, K::Flag, 0, 0, true, false,
     "landmark targets on the limbs only (not the shoulders, hips and face)"},
    {"landmark_offset_frames", &S::landmark_offset_frames, K::Whole, 0, 10, 2, 0,
     "a key's landmark offsets: the mean over the key and this many frames each side"},
    {"silhouette", &S::silhouette, K::AtLeastZero, 0, 0, 0.0, 0.0,
     "weight of the term pulling the model over foreground pixels it leaves uncovered"},
    {"silhouette_tau", &S::silhouette_tau, K::AboveZero, 0, 0, 0.1, 0.1,
     "colour distance (0-1 BGR) to the background that is foreground"},
    {"silhouette_sigma", &S::silhouette_sigma, K::AboveZero, 0, 0, 2.0, 2.0,
     "Cauchy scale of the uncovered distance (pixels of the level)"},
    {"silhouette_reach", &S::silhouette_reach, K::AboveZero, 0, 0, 10.0, 10.0,
     "pixels farther than this beyond every capsule are ignored"},
    {"silhouette_stride", &S::silhouette_stride, K::Whole, 1, 16, 2, 2,
     "every this many pixels of the level, both ways"},
    {"pose_prior", &S::pose_prior, K::AtLeastZero, 0, 0, 1e-4, 0,
     "weight keeping each ball joint near the directions its keys use; 0 = off"},
    {"pose_prior_spread", &S::pose_prior_spread, K::AboveZero, 0, 0, 0.05, 0.05,
     "added to the keys' spread there (quaternion vector part)"},
    {"depth_prior", &S::depth_prior, K::AtLeastZero, 0, 0, 100.0, 0,
     "weight per m^2 keeping camera depths at the keyframe spline's"},
    {"depth_prior_trunk", &S::depth_prior_trunk, K::Flag, 0, 0, true, true,
     "... and the trunk links' (subtrees of 2+ leaves) far ends"},
    {"depth_prior_root_only", &S::depth_prior_root_only, K::Flag, 0, 0, true, true,
     "the depth prior holds only the pelvis (root) link"},
    {"depth_prior_limbs", &S::depth_prior_limbs, K::AtLeastZero, 0, 0, 30.0, 0,
     "weight per m^2 keeping the other links' far ends (not the legs) at the spline's lean"},
  };
}

// What each problem sees, the schedule, the joint refinement's own terms and Ceres.
std::vector<Row> schedule_rows() {
  using K = Kind;
  return {
    {"anchor_keys", &S::anchor_keys, K::Whole, 1, 2, 2, 2,
     "1: the nearest keyframe anchors a frame; 2: both neighbours"},
    {"tukey_sigma", &S::tukey_sigma, K::AboveZero, 0, 0, 0.1, 0.1,
     "Tukey biweight scale on intensity differences (0-1 scale, eq. 15)"},
    {"subtree_points", &S::subtree_points, K::Flag, 0, 0, true, false,
     "a level's problem also sees its descendants' points, carried rigidly"},
    {"carried_points", &S::carried_points, K::Whole, 0, 100000, 96, 96,
     "at most this many descendants' points per link and level"},
    {"knot_spacing", &S::knot_spacing, K::Spacing, 0, 1000, "auto", 0,
     "extra free knots every this many frames between keys; 0 = none; \"auto\": 0.15 s"},
    {"sweeps", &S::sweeps, K::Whole, 1, 20, 1, 1,
     "level-by-level passes (visibility recomputed before each)"},
    {"retrack", &S::retrack, K::Flag, 0, 0, false, false,
     "a first fit on half-size tracks, then full-size tracks started from its motion"},
    {"joint_iterations", &S::joint_iterations, K::Whole, 0, 1000, 15, 0,
     "iterations of the joint refinement of all links after the level passes (0 = none)"},
    {"window_frames", &S::window_frames, K::Whole, 0, 1000000, 500, 0,
     "a longer range is solved in windows of about this many frames split at keys (0 = at once)"},
    {"still", &S::still, K::AtLeastZero, 0, 0, 30.0, 0,
     "weight per m^2 keeping a point still where its track stands still; 0 = off"},
    {"still_speed", &S::still_speed, K::AboveZero, 0, 0, 0.002, 0.002,
     "track motion scale (m/frame at the point's depth) of the still term's weight"},
    {"still_floor_only", &S::still_floor_only, K::Flag, 0, 0, true, true,
     "only the links that reach the floor at the keys (feet)"},
    {"still_reach", &S::still_reach, K::AboveZero, 0, 0, 6.0, 6.0,
     "... and only where the model's pixel is this close to the track (full-resolution px)"},
    {"floor", &S::floor, K::AtLeastZero, 0, 0, 0.3, 0,
     "weight per m^2 pulling the feet to their lowest keyframe height; 0 = off"},
    {"floor_reach", &S::floor_reach, K::AboveZero, 0, 0, 0.05, 0.05,
     "Tukey scale (m) of the floor term: ends farther above are left be"},
    {"joint_anchor", &S::joint_anchor, K::Flag, 0, 0, false, false,
     "the joint refinement also fits the keyframe-appearance anchor"},
    {"pyramid", &S::pyramid, K::Levels, 0, 5, json::array({2}), json::array({1}),
     "image pyramid levels to fit on, coarse to fine (0 = full)"},
    {"min_pyramid_width", &S::min_pyramid_width, K::Whole, 16, 100000, 160, 160,
     "coarser pyramid levels than this many pixels wide are not used"},
    {"points_per_link", &S::points_per_link, K::Whole, 4, 2000, 32, 32,
     "surface sample points per link cylinder"},
    {"max_iterations", &S::max_iterations, K::Whole, 0, 1000, 4, 8,
     "iterations per level, sweep and pyramid level of the level pass (0 = no such pass)"},
    {"blur", &S::blur, K::AtLeastZero, 0, 0, 2.0, 2.0,
     "Gaussian blur (pixels of the pyramid level) before sampling"},
    {"min_facing", &S::min_facing, K::Cosine, 0, 0, 0.3, 0.3,
     "a point is used when its normal faces the camera by this cosine"},
    {"threads", &S::threads, K::Whole, 1, 64, 2, 2,
     "Ceres threads"},
    {"quaternion_norm", &S::quaternion_norm, K::AtLeastZero, 0, 0, 1e-3, 1e-3,
     "weight keeping free quaternion knots near unit length"},
  };
}

// clang-format on

// The settings table: every key of the solver block, once.
const std::vector<Row>& rows() {
  static const std::vector<Row> table = [] {
    std::vector<Row> all;
    for (auto group : {image_term_rows, track_rows, prior_rows, schedule_rows}) {
      std::vector<Row> rows = group();
      all.insert(all.end(), rows.begin(), rows.end());
    }
    return all;
  }();
  return table;
}

const Row* find_row(const std::string& key) {
  for (const Row& row : rows())
    if (key == row.key) return &row;
  return nullptr;
}

const char* tangent_name(TangentRule rule) {
  return rule == TangentRule::Paper ? "paper" : "catmull_rom";
}

// A whole number in [lo, hi] for `at` ("shot.json: solver.sweeps").
int whole_in(const json& v, const std::string& at, int lo, int hi) {
  const int x = whole_number(v, at);
  if (x < lo || x > hi) {
    throw ShotError(at + ": must be a whole number in [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "], got " + describe(v));
  }
  return x;
}

double number_of(const Row& row, const json& v, const std::string& at) {
  const double x = finite_number(v, at);
  const bool above_zero = row.kind == Kind::AboveZero || row.kind == Kind::Share;
  if (row.kind == Kind::Cosine) {
    if (x < 0 || x >= 1) throw ShotError(at + ": must be in [0, 1), got " + describe(v));
    return x;
  }
  if (x < 0 || (above_zero && x == 0)) {
    throw ShotError(at + ": must be " + (above_zero ? "> 0" : ">= 0") + ", got " + describe(v));
  }
  if (row.kind == Kind::Share && x > 1) {
    throw ShotError(at + ": must be in (0, 1], got " + describe(v));
  }
  return x;
}

int auto_whole_of(const Row& row, const json& v, const std::string& at) {
  if (v.is_string() && v.get<std::string>() == "auto") return -1;
  if (v.is_string()) throw ShotError(at + ": must be \"auto\" or a whole number, got " + v.dump());
  const int x = whole_in(v, at, row.lo, row.hi);
  if (row.kind == Kind::Spacing && x == 1)
    throw ShotError(at + ": must be 0 (no extra knots) or at least 2");
  return x;
}

std::vector<int> levels_of(const Row& row, const json& v, const std::string& at) {
  if (!v.is_array() || v.empty()) {
    throw ShotError(at + ": must be a non-empty array of levels, coarse to fine");
  }
  std::vector<int> levels;
  for (size_t i = 0; i < v.size(); ++i) {
    levels.push_back(whole_in(v[i], at + "[" + std::to_string(i) + "]", row.lo, row.hi));
    if (i > 0 && levels[i] > levels[i - 1]) {
      throw ShotError(at + ": levels must run coarse to fine (decreasing)");
    }
  }
  return levels;
}

// Sets row's member of `s` from `v`, or throws ShotError naming `at`.
void read_row(const Row& row, const json& v, S& s, const std::string& at) {
  switch (row.kind) {
    case Kind::Mode:
      s.*std::get<std::string S::*>(row.member) = v.get<std::string>();
      return;
    case Kind::Tangents:
      if (v == "paper") {
        s.*std::get<TangentRule S::*>(row.member) = TangentRule::Paper;
      } else if (v == "catmull_rom") {
        s.*std::get<TangentRule S::*>(row.member) = TangentRule::CatmullRom;
      } else {
        throw ShotError(at + ": must be \"catmull_rom\" or \"paper\", got " + describe(v));
      }
      return;
    case Kind::AtLeastZero:
    case Kind::AboveZero:
    case Kind::Share:
    case Kind::Cosine:
      s.*std::get<double S::*>(row.member) = number_of(row, v, at);
      return;
    case Kind::Flag:
      if (!v.is_boolean()) throw ShotError(at + ": must be true or false");
      s.*std::get<bool S::*>(row.member) = v.get<bool>();
      return;
    case Kind::Whole:
      s.*std::get<int S::*>(row.member) = whole_in(v, at, row.lo, row.hi);
      return;
    case Kind::AutoWhole:
    case Kind::Spacing:
      s.*std::get<int S::*>(row.member) = auto_whole_of(row, v, at);
      return;
    case Kind::Levels:
      s.*std::get<std::vector<int> S::*>(row.member) = levels_of(row, v, at);
      return;
  }
}

json write_row(const Row& row, const S& s) {
  switch (row.kind) {
    case Kind::Mode:
      return s.*std::get<std::string S::*>(row.member);
    case Kind::Tangents:
      return tangent_name(s.*std::get<TangentRule S::*>(row.member));
    case Kind::AtLeastZero:
    case Kind::AboveZero:
    case Kind::Share:
    case Kind::Cosine:
      return s.*std::get<double S::*>(row.member);
    case Kind::Flag:
      return s.*std::get<bool S::*>(row.member);
    case Kind::Whole:
      return s.*std::get<int S::*>(row.member);
    case Kind::AutoWhole:
    case Kind::Spacing: {
      const int x = s.*std::get<int S::*>(row.member);
      return x < 0 ? json("auto") : json(x);
    }
    case Kind::Levels:
      return s.*std::get<std::vector<int> S::*>(row.member);
  }
  return nullptr;
}

// Every member from one column of the table (the table's own values pass its checks).
void fill_preset(S& s, bool paper) {
  for (const Row& row : rows())
    read_row(row, paper ? row.paper_value : row.default_value, s, "settings table");
}

}  // namespace

SolverSettings::SolverSettings() { fill_preset(*this, false); }

std::vector<SolverSettingDoc> solver_setting_docs() {
  std::vector<SolverSettingDoc> out;
  for (const Row& row : rows())
    out.push_back({row.key, row.default_value, row.paper_value, row.doc});
  return out;
}

int knot_spacing_frames(const SolverSettings& s, double fps) {
  if (s.knot_spacing >= 0) return s.knot_spacing;
  return std::max(2, static_cast<int>(std::lround(0.15 * fps)));
}

SolverSettings settings_for_mode(const std::string& mode, const std::string& where) {
  SolverSettings s;
  if (mode == "default") return s;
  if (mode == "paper") {
    fill_preset(s, true);
    return s;
  }
  throw ShotError(where + ": unknown mode '" + mode + "' (known: default, paper)");
}

void apply_solver_block(SolverSettings& s, const json& block, const std::string& where) {
  if (!block.is_object()) throw ShotError(where + ": must be an object");
  if (block.contains("mode")) {
    const json& m = block.at("mode");
    if (!m.is_string()) throw ShotError(where + ".mode: must be \"default\" or \"paper\"");
    s = settings_for_mode(m.get<std::string>(), where + ".mode");
  }
  for (const auto& item : block.items()) {
    const std::string& key = item.key();
    if (key == "mode") continue;
    const Row* row = find_row(key);
    if (!row) {
      std::set<std::string> keys;
      for (const Row& r : rows()) keys.insert(r.key);
      std::string known;
      for (const std::string& k : keys) known += (known.empty() ? "" : ", ") + k;
      throw ShotError(where + "." + key + ": unknown setting (known: " + known + ")");
    }
    read_row(*row, item.value(), s, where + "." + key);
  }
}

json settings_to_json(const SolverSettings& s) {
  json out = json::object();
  for (const Row& row : rows()) out[row.key] = write_row(row, s);
  return out;
}

// Terms only the level-by-level pass fits would silently do nothing without it.
void check_level_pass_terms(const SolverSettings& s, const std::string& where,
                            const json& overrides, const std::string& override_where) {
  for (const auto& [key, weight] :
       {std::pair<const char*, double>{"silhouette", s.silhouette}, {"foreground", s.foreground}}) {
    if (weight > 0 && s.max_iterations == 0) {
      const bool overridden = overrides.contains(key) || overrides.contains("max_iterations");
      throw ShotError((overridden ? override_where : where) + "." + key +
                      ": fitted by the level-by-level pass only, which max_iterations 0 turns "
                      "off (set max_iterations, e.g. 8)");
    }
  }
}

SolverSettings resolve_settings(const Shot& shot, const std::string& mode, const json& overrides) {
  SolverSettings s;
  if (!mode.empty()) {
    s = settings_for_mode(mode, "mode");
    json block = shot.solver_block;
    block.erase("mode");  // the caller's mode wins over the file's
    apply_solver_block(s, block, shot.path + ": solver");
  } else {
    apply_solver_block(s, shot.solver_block, shot.path + ": solver");
  }
  json extra = overrides.is_null() ? json::object() : overrides;
  if (!extra.is_object()) throw ShotError("settings: must be an object");
  if (!mode.empty()) extra.erase("mode");
  apply_solver_block(s, extra, "settings");
  check_level_pass_terms(s, shot.path + ": solver", extra, "settings");
  return s;
}

}  // namespace kagami
