// Reading and validating kagami-shot/1 files and the solver settings they carry.
#include "kagami/shot.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "footage_files.hpp"
#include "json_read.hpp"
#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"

namespace kagami {

namespace {

using json = nlohmann::json;

std::string folder_of(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// Python's json module writes NaN and Infinity as bare words, which JSON does not allow. Turn
// them (outside strings) into strings so that the field holding one is named in the error.
std::string quote_non_numbers(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      out += c;
      if (c == '\\' && i + 1 < text.size()) {
        out += text[++i];
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
      out += c;
      continue;
    }
    bool replaced = false;
    if (c != '-' && c != 'I' && c != 'N') {
      out += c;
      continue;
    }
    for (const char* word : {"-Infinity", "Infinity", "NaN"}) {
      const size_t n = std::char_traits<char>::length(word);
      if (text.compare(i, n, word) == 0) {
        out += '"';
        out += word;
        out += '"';
        i += n - 1;
        replaced = true;
        break;
      }
    }
    if (!replaced) out += c;
  }
  return out;
}

using json_read::describe;

double finite_number(const json& value, const std::string& where) {
  if (value.is_string() && (value == "NaN" || value == "Infinity" || value == "-Infinity")) {
    throw ShotError(where + ": " + value.get<std::string>() + " is not a finite number");
  }
  if (!value.is_number()) throw ShotError(where + ": must be a number, got " + describe(value));
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw ShotError(where + ": must be a finite number");
  return x;
}

int whole_number(const json& value, const std::string& where) {
  const double x = finite_number(value, where);
  if (x != std::floor(x) || std::abs(x) > 1e9) {
    throw ShotError(where + ": must be a whole number, got " + describe(value));
  }
  return static_cast<int>(x);
}

const json& field(const json& object, const char* key, const std::string& where) {
  if (!object.contains(key)) throw ShotError(where + "." + key + ": missing");
  return object.at(key);
}

void check_vector(const json& value, size_t size, const std::string& where) {
  if (!value.is_array() || value.size() != size) {
    throw ShotError(where + ": must be an array of " + std::to_string(size) + " numbers, got " +
                    describe(value));
  }
  for (size_t i = 0; i < size; ++i) finite_number(value[i], where + "[" + std::to_string(i) + "]");
}

void check_quaternion(const json& value, const std::string& where) {
  check_vector(value, 4, where);
  double norm2 = 0;
  for (int i = 0; i < 4; ++i) norm2 += value[i].get<double>() * value[i].get<double>();
  const double norm = std::sqrt(norm2);
  if (std::abs(norm - 1) > kQuaternionNormTolerance) {
    std::ostringstream msg;
    msg << where << ": quaternion [w,x,y,z] must have unit length, |q| = " << norm;
    throw ShotError(msg.str());
  }
}

// Contract pose fields of a keyframe, checked field by field before pose_from_json.
void check_keyframe_pose(const Model& body, const json& key, const std::string& where) {
  check_vector(field(key, "root_position", where), 3, where + ".root_position");
  check_quaternion(field(key, "root_rotation", where), where + ".root_rotation");
  if (key.contains("rotations")) {
    const json& rotations = key.at("rotations");
    if (!rotations.is_object()) throw ShotError(where + ".rotations: must be an object");
    for (const auto& item : rotations.items()) {
      const std::string rwhere = where + ".rotations." + item.key();
      const int link = body.find(item.key());
      if (link < 0) throw ShotError(rwhere + ": names no link of the body");
      if (link == 0) {
        throw ShotError(rwhere + ": the root's rotation is root_rotation, not a rotations entry");
      }
      check_quaternion(item.value(), rwhere);
    }
  }
  for (const auto& item : key.items()) {
    static const std::set<std::string> known = {"frame", "root_position", "root_rotation",
                                                "rotations"};
    if (!known.count(item.key())) throw ShotError(where + "." + item.key() + ": unknown field");
  }
}

const char* tangent_name(TangentRule rule) {
  return rule == TangentRule::Paper ? "paper" : "catmull_rom";
}

}  // namespace

int knot_spacing_frames(const SolverSettings& s, double fps) {
  if (s.knot_spacing >= 0) return s.knot_spacing;
  return std::max(2, static_cast<int>(std::lround(0.15 * fps)));
}

SolverSettings settings_for_mode(const std::string& mode, const std::string& where) {
  SolverSettings s;
  if (mode == "default") return s;
  if (mode == "paper") {
    // METHOD.md §4: eq. 10 tangents, keyframes as the only knots, one level-by-level pass,
    // frame-to-frame brightness constancy only, at full resolution.
    s.mode = "paper";
    s.tangents = TangentRule::Paper;
    s.alpha = 1e-3;
    s.anchor = 0;
    s.depth_prior = 0;
    s.depth_prior_limbs = 0;
    s.pose_prior = 0;
    s.foreground = 0;
    s.tracks = 0;
    s.flow = 0;
    s.knot_spacing = 0;
    s.subtree_points = false;
    s.sweeps = 1;
    s.joint_iterations = 0;
    s.max_iterations = 8;
    s.still = 0;
    s.floor = 0;
    s.background_pull = 0;
    s.pyramid = {1};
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
  auto positive = [&](const std::string& key, const json& v, bool allow_zero) {
    const double x = finite_number(v, where + "." + key);
    if (x < 0 || (!allow_zero && x == 0)) {
      throw ShotError(where + "." + key + ": must be " + (allow_zero ? ">= 0" : "> 0") + ", got " +
                      describe(v));
    }
    return x;
  };
  auto integer = [&](const std::string& key, const json& v, int lo, int hi) {
    const int x = whole_number(v, where + "." + key);
    if (x < lo || x > hi) {
      throw ShotError(where + "." + key + ": must be a whole number in [" + std::to_string(lo) +
                      ", " + std::to_string(hi) + "], got " + describe(v));
    }
    return x;
  };
  // "auto" (returned as -1) or a whole number in [lo, hi].
  auto auto_or_integer = [&](const std::string& key, const json& v, int lo, int hi) {
    if (v.is_string() && v.get<std::string>() == "auto") return -1;
    if (v.is_string())
      throw ShotError(where + "." + key + ": must be \"auto\" or a whole number, got " + v.dump());
    return integer(key, v, lo, hi);
  };
  auto boolean = [&](const std::string& key, const json& v) {
    if (!v.is_boolean()) throw ShotError(where + "." + key + ": must be true or false");
    return v.get<bool>();
  };
  for (const auto& item : block.items()) {
    const std::string& key = item.key();
    const json& v = item.value();
    if (key == "mode") {
    } else if (key == "tangents") {
      if (v == "paper") {
        s.tangents = TangentRule::Paper;
      } else if (v == "catmull_rom") {
        s.tangents = TangentRule::CatmullRom;
      } else {
        throw ShotError(where + ".tangents: must be \"catmull_rom\" or \"paper\", got " +
                        describe(v));
      }
    } else if (key == "alpha") {
      s.alpha = positive(key, v, true);
    } else if (key == "beta") {
      s.beta = positive(key, v, true);
    } else if (key == "anchor") {
      s.anchor = positive(key, v, true);
    } else if (key == "tukey_sigma") {
      s.tukey_sigma = positive(key, v, false);
    } else if (key == "knot_spacing") {
      s.knot_spacing = auto_or_integer(key, v, 0, 1000);
      if (s.knot_spacing == 1)
        throw ShotError(where + ".knot_spacing: must be 0 (no extra knots) or at least 2");
    } else if (key == "foreground") {
      s.foreground = positive(key, v, true);
    } else if (key == "foreground_tau") {
      s.foreground_tau = positive(key, v, false);
    } else if (key == "foreground_blur") {
      s.foreground_blur = positive(key, v, true);
    } else if (key == "tracks") {
      s.tracks = positive(key, v, true);
    } else if (key == "track_sigma") {
      s.track_sigma = positive(key, v, false);
    } else if (key == "track_halflife") {
      s.track_halflife = positive(key, v, false);
    } else if (key == "track_consistency") {
      s.track_consistency = positive(key, v, false);
    } else if (key == "track_consistency_relative") {
      s.track_consistency_relative = positive(key, v, true);
    } else if (key == "track_pyramid") {
      s.track_pyramid = integer(key, v, 0, 5);
    } else if (key == "track_finest_scale") {
      s.track_finest_scale = auto_or_integer(key, v, 0, 4);
    } else if (key == "track_auto_height") {
      s.track_auto_height = positive(key, v, true);
    } else if (key == "track_key_check") {
      s.track_key_check = positive(key, v, true);
    } else if (key == "background_pull") {
      s.background_pull = positive(key, v, true);
    } else if (key == "background_pull_min") {
      s.background_pull_min = positive(key, v, true);
    } else if (key == "background_pull_reach") {
      s.background_pull_reach = positive(key, v, false);
    } else if (key == "background_pull_legs") {
      s.background_pull_legs = boolean(key, v);
    } else if (key == "background_pull_share") {
      s.background_pull_share = positive(key, v, false);
      if (s.background_pull_share > 1)
        throw ShotError(where + "." + key + ": must be in (0, 1], got " + describe(v));
    } else if (key == "retrack") {
      s.retrack = boolean(key, v);
    } else if (key == "track_max_width") {
      s.track_max_width = integer(key, v, 0, 100000);
    } else if (key == "track_smoothness") {
      s.track_smoothness = positive(key, v, true);
    } else if (key == "track_blur") {
      s.track_blur = positive(key, v, true);
    } else if (key == "flow") {
      s.flow = positive(key, v, true);
    } else if (key == "flow_sigma") {
      s.flow_sigma = positive(key, v, false);
    } else if (key == "silhouette") {
      s.silhouette = positive(key, v, true);
    } else if (key == "silhouette_tau") {
      s.silhouette_tau = positive(key, v, false);
    } else if (key == "silhouette_sigma") {
      s.silhouette_sigma = positive(key, v, false);
    } else if (key == "silhouette_reach") {
      s.silhouette_reach = positive(key, v, false);
    } else if (key == "silhouette_stride") {
      s.silhouette_stride = integer(key, v, 1, 16);
    } else if (key == "depth_prior") {
      s.depth_prior = positive(key, v, true);
    } else if (key == "pose_prior") {
      s.pose_prior = positive(key, v, true);
    } else if (key == "pose_prior_spread") {
      s.pose_prior_spread = positive(key, v, false);
    } else if (key == "depth_prior_trunk") {
      s.depth_prior_trunk = boolean(key, v);
    } else if (key == "depth_prior_root_only") {
      s.depth_prior_root_only = boolean(key, v);
    } else if (key == "depth_prior_limbs") {
      s.depth_prior_limbs = positive(key, v, true);
    } else if (key == "anchor_keys") {
      s.anchor_keys = integer(key, v, 1, 2);
    } else if (key == "carried_points") {
      s.carried_points = integer(key, v, 0, 100000);
    } else if (key == "subtree_points") {
      s.subtree_points = boolean(key, v);
    } else if (key == "sweeps") {
      s.sweeps = integer(key, v, 1, 20);
    } else if (key == "joint_iterations") {
      s.joint_iterations = integer(key, v, 0, 1000);
    } else if (key == "still") {
      s.still = positive(key, v, true);
    } else if (key == "still_speed") {
      s.still_speed = positive(key, v, false);
    } else if (key == "still_floor_only") {
      s.still_floor_only = boolean(key, v);
    } else if (key == "still_reach") {
      s.still_reach = positive(key, v, false);
    } else if (key == "floor") {
      s.floor = positive(key, v, true);
    } else if (key == "floor_reach") {
      s.floor_reach = positive(key, v, false);
    } else if (key == "joint_anchor") {
      s.joint_anchor = boolean(key, v);
    } else if (key == "pyramid") {
      if (!v.is_array() || v.empty()) {
        throw ShotError(where + ".pyramid: must be a non-empty array of levels, coarse to fine");
      }
      s.pyramid.clear();
      for (size_t i = 0; i < v.size(); ++i) {
        s.pyramid.push_back(integer(key + "[" + std::to_string(i) + "]", v[i], 0, 5));
        if (i > 0 && s.pyramid[i] > s.pyramid[i - 1]) {
          throw ShotError(where + ".pyramid: levels must run coarse to fine (decreasing)");
        }
      }
    } else if (key == "min_pyramid_width") {
      s.min_pyramid_width = integer(key, v, 16, 100000);
    } else if (key == "points_per_link") {
      s.points_per_link = integer(key, v, 4, 2000);
    } else if (key == "max_iterations") {
      s.max_iterations = integer(key, v, 0, 1000);
    } else if (key == "blur") {
      s.blur = positive(key, v, true);
    } else if (key == "min_facing") {
      s.min_facing = finite_number(v, where + ".min_facing");
      if (s.min_facing < 0 || s.min_facing >= 1) {
        throw ShotError(where + ".min_facing: must be in [0, 1), got " + describe(v));
      }
    } else if (key == "threads") {
      s.threads = integer(key, v, 1, 64);
    } else if (key == "quaternion_norm") {
      s.quaternion_norm = positive(key, v, true);
    } else {
      // The known keys are the ones settings_to_json writes (the same set this parser reads).
      const json defaults = settings_to_json(SolverSettings());
      std::string known;
      for (const auto& k : defaults.items()) known += (known.empty() ? "" : ", ") + k.key();
      throw ShotError(where + "." + key + ": unknown setting (known: " + known + ")");
    }
  }
}

// Terms only the level-by-level pass fits would silently do nothing without it.
// `overrides` (with its name `override_where`) is the block merged over `where`'s: the message
// names the one the offending key or max_iterations came from.
static void check_level_pass_terms(const SolverSettings& s, const std::string& where,
                                   const json& overrides = json::object(),
                                   const std::string& override_where = "") {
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

json settings_to_json(const SolverSettings& s) {
  const json finest = s.track_finest_scale < 0 ? json("auto") : json(s.track_finest_scale);
  return {{"mode", s.mode},
          {"tangents", tangent_name(s.tangents)},
          {"alpha", s.alpha},
          {"beta", s.beta},
          {"anchor", s.anchor},
          {"tukey_sigma", s.tukey_sigma},
          {"anchor_keys", s.anchor_keys},
          {"foreground", s.foreground},
          {"foreground_tau", s.foreground_tau},
          {"foreground_blur", s.foreground_blur},
          {"tracks", s.tracks},
          {"track_sigma", s.track_sigma},
          {"track_halflife", s.track_halflife},
          {"track_consistency", s.track_consistency},
          {"track_consistency_relative", s.track_consistency_relative},
          {"track_pyramid", s.track_pyramid},
          {"track_finest_scale", finest},
          {"track_auto_height", s.track_auto_height},
          {"track_key_check", s.track_key_check},
          {"background_pull", s.background_pull},
          {"background_pull_min", s.background_pull_min},
          {"background_pull_reach", s.background_pull_reach},
          {"background_pull_legs", s.background_pull_legs},
          {"background_pull_share", s.background_pull_share},
          {"track_max_width", s.track_max_width},
          {"track_blur", s.track_blur},
          {"track_smoothness", s.track_smoothness},
          {"flow", s.flow},
          {"flow_sigma", s.flow_sigma},
          {"silhouette", s.silhouette},
          {"silhouette_tau", s.silhouette_tau},
          {"silhouette_sigma", s.silhouette_sigma},
          {"silhouette_reach", s.silhouette_reach},
          {"silhouette_stride", s.silhouette_stride},
          {"pose_prior", s.pose_prior},
          {"pose_prior_spread", s.pose_prior_spread},
          {"depth_prior", s.depth_prior},
          {"depth_prior_root_only", s.depth_prior_root_only},
          {"depth_prior_limbs", s.depth_prior_limbs},
          {"depth_prior_trunk", s.depth_prior_trunk},
          {"subtree_points", s.subtree_points},
          {"carried_points", s.carried_points},
          {"knot_spacing", s.knot_spacing < 0 ? json("auto") : json(s.knot_spacing)},
          {"sweeps", s.sweeps},
          {"joint_iterations", s.joint_iterations},
          {"retrack", s.retrack},
          {"joint_anchor", s.joint_anchor},
          {"floor", s.floor},
          {"floor_reach", s.floor_reach},
          {"still", s.still},
          {"still_speed", s.still_speed},
          {"still_reach", s.still_reach},
          {"still_floor_only", s.still_floor_only},
          {"pyramid", s.pyramid},
          {"min_pyramid_width", s.min_pyramid_width},
          {"points_per_link", s.points_per_link},
          {"max_iterations", s.max_iterations},
          {"blur", s.blur},
          {"min_facing", s.min_facing},
          {"threads", s.threads},
          {"quaternion_norm", s.quaternion_norm}};
}

Shot load_shot(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ShotError(path + ": cannot be opened");
  std::stringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw ShotError(path + ": cannot be read");
  json document;
  try {
    document = json_read::parse_bounded<ShotError>(quote_non_numbers(buffer.str()), path);
  } catch (const json::parse_error& e) {
    std::string what = e.what();
    const size_t colon = what.find(": ");
    throw ShotError(path + ": is not valid JSON (" +
                    (colon == std::string::npos ? what : what.substr(colon + 2)) + ")");
  }
  return shot_from_json(document, path);
}

Shot shot_from_json(const json& document, const std::string& path) {
  const std::string& w = path;  // every message starts with the file
  if (!document.is_object()) throw ShotError(w + ": must be a JSON object");
  Shot shot;
  shot.path = path;

  const json& format = field(document, "format", w);
  if (format != "kagami-shot/1") {
    throw ShotError(w + ": format: must be \"kagami-shot/1\", got " + describe(format));
  }

  // Frames.
  shot.first_frame = document.contains("first_frame")
                         ? whole_number(document.at("first_frame"), w + ": first_frame")
                         : 1;
  const json& frames = field(document, "frames", w);
  if (!frames.is_array() || frames.size() != 2) {
    throw ShotError(w + ": frames: must be [first, last], got " + describe(frames));
  }
  shot.frame_begin = whole_number(frames[0], w + ": frames[0]");
  shot.frame_end = whole_number(frames[1], w + ": frames[1]");
  if (shot.frame_end < shot.frame_begin + 1) {
    throw ShotError(w + ": frames: [" + std::to_string(shot.frame_begin) + ", " +
                    std::to_string(shot.frame_end) + "] must hold at least two frames");
  }
  if (shot.frame_begin < shot.first_frame) {
    throw ShotError(w + ": frames: starts at " + std::to_string(shot.frame_begin) +
                    ", before the footage's first frame " + std::to_string(shot.first_frame));
  }
  shot.fps = document.contains("fps") ? finite_number(document.at("fps"), w + ": fps") : 30.0;
  if (shot.fps <= 0) throw ShotError(w + ": fps: must be > 0");

  // Footage.
  const json& footage = field(document, "footage", w);
  if (!footage.is_string() || footage.get<std::string>().empty()) {
    throw ShotError(w + ": footage: must be a file name or an image-sequence pattern");
  }
  const std::string footage_name = footage.get<std::string>();
  shot.footage_path = footage_name[0] == '/' ? footage_name : folder_of(path) + footage_name;
  shot.footage_path = std::filesystem::absolute(shot.footage_path).lexically_normal().string();
  FootageInfo info;
  try {
    info = probe_footage(shot.footage_path, shot.first_frame, w + ": footage");
  } catch (const FootageError& e) {
    throw ShotError(e.what());
  }
  const int last_image_frame = shot.first_frame + info.image_count - 1;
  if (info.image_sequence && shot.frame_end > last_image_frame &&
      last_image_frame >= shot.frame_begin) {
    const std::string missing =
        sequence_frame_file(shot.footage_path, shot.first_frame, last_image_frame + 1);
    throw ShotError(w + ": footage: frame " + std::to_string(last_image_frame + 1) + " ('" +
                    missing + "') " + footage_file_problem(missing) + ", inside frames [" +
                    std::to_string(shot.frame_begin) + ", " + std::to_string(shot.frame_end) +
                    "] (the image sequence stops, or has a gap, after frame " +
                    std::to_string(last_image_frame) + ")");
  }
  if (info.image_count > 0 && shot.frame_end > last_image_frame) {
    throw ShotError(w + ": frames: [" + std::to_string(shot.frame_begin) + ", " +
                    std::to_string(shot.frame_end) + "] runs past the footage, whose frames are [" +
                    std::to_string(shot.first_frame) + ", " + std::to_string(last_image_frame) +
                    "]");
  }

  // Camera.
  try {
    shot.camera = camera_from_json(field(document, "camera", w), w + ": camera");
  } catch (const CameraError& e) {
    throw ShotError(e.what());
  }
  if (shot.camera.width != info.width || shot.camera.height != info.height) {
    throw ShotError(w + ": camera: is " + std::to_string(shot.camera.width) + "x" +
                    std::to_string(shot.camera.height) + " but the footage is " +
                    std::to_string(info.width) + "x" + std::to_string(info.height));
  }

  // Body.
  try {
    shot.body = body_from_json(field(document, "body", w));
  } catch (const BodyError& e) {
    throw ShotError(w + ": " + e.what());
  }

  // Keyframes.
  const json& keys = field(document, "keyframes", w);
  if (!keys.is_array()) throw ShotError(w + ": keyframes: must be an array");
  if (keys.size() < 2) {
    throw ShotError(w + ": keyframes: needs at least two keyframes, has " +
                    std::to_string(keys.size()));
  }
  std::set<int> seen;
  for (size_t i = 0; i < keys.size(); ++i) {
    const std::string kw = w + ": keyframes[" + std::to_string(i) + "]";
    const json& key = keys[i];
    if (!key.is_object()) throw ShotError(kw + ": must be an object");
    const int frame = whole_number(field(key, "frame", kw), kw + ".frame");
    if (frame < shot.frame_begin || frame > shot.frame_end) {
      throw ShotError(kw + ".frame: " + std::to_string(frame) + " is outside frames [" +
                      std::to_string(shot.frame_begin) + ", " + std::to_string(shot.frame_end) +
                      "]");
    }
    if (!seen.insert(frame).second) {
      throw ShotError(kw + ".frame: frame " + std::to_string(frame) + " is keyed twice");
    }
    check_keyframe_pose(shot.body, key, kw);
    Keyframe k;
    k.frame = frame;
    try {
      k.pose = pose_from_json(shot.body, key, kw);
    } catch (const PoseError& e) {
      throw ShotError(e.what());
    }
    // A body entirely behind the camera cannot be seen at all: a wrong camera or pose.
    Kinematics kin;
    forward_kinematics(shot.body, k.pose, kin);
    bool any_in_front = false;
    for (int l = 0; l < shot.body.size(); ++l) {
      any_in_front = any_in_front || shot.camera.to_camera(kin.joint[l]).z() > 0 ||
                     shot.camera.to_camera(kin.tip[l]).z() > 0;
    }
    if (!any_in_front) {
      throw ShotError(kw +
                      ": the body is entirely behind the camera (check camera.world_to_camera)");
    }
    shot.keyframes.push_back(k);
  }
  std::sort(shot.keyframes.begin(), shot.keyframes.end(),
            [](const Keyframe& a, const Keyframe& b) { return a.frame < b.frame; });

  // Solver settings.
  if (document.contains("solver")) shot.solver_block = document.at("solver");
  shot.settings = SolverSettings();
  apply_solver_block(shot.settings, shot.solver_block, w + ": solver");
  check_level_pass_terms(shot.settings, w + ": solver");
  return shot;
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

json shot_to_json(const Shot& shot) {
  json keys = json::array();
  for (const Keyframe& k : shot.keyframes) {
    json key = pose_to_json(shot.body, k.pose);
    key["frame"] = k.frame;
    keys.push_back(key);
  }
  return {{"format", "kagami-shot/1"},
          {"footage", shot.footage_path},
          {"first_frame", shot.first_frame},
          {"frames", {shot.frame_begin, shot.frame_end}},
          {"fps", shot.fps},
          {"camera", camera_to_json(shot.camera)},
          {"body", body_to_json(shot.body)},
          {"keyframes", keys},
          {"solver", shot.solver_block}};
}

}  // namespace kagami
