// Reading and validating kagami-shot/1 files (their solver block: settings.cpp).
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
#include "shot_read.hpp"

namespace kagami {

namespace {

using json = nlohmann::json;
using shot_read::describe;
using shot_read::finite_number;
using shot_read::whole_number;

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

}  // namespace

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

// The frame range and rate.
static void read_frames(const json& document, const std::string& w, Shot& shot) {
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
}

// The footage, probed, and the camera, which must match its size.
static void read_footage_and_camera(const json& document, const std::string& w, Shot& shot) {
  const json& footage = field(document, "footage", w);
  if (!footage.is_string() || footage.get<std::string>().empty()) {
    throw ShotError(w + ": footage: must be a file name or an image-sequence pattern");
  }
  const std::string footage_name = footage.get<std::string>();
  shot.footage_path = footage_name[0] == '/' ? footage_name : folder_of(w) + footage_name;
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
}

// The optional record of what the footage is: the image count the frame numbers were made for,
// and for a constant-rate copy its original and how it was made (docs/formats.md).
static void read_footage_record(const json& document, const std::string& w, Shot& shot) {
  if (document.contains("footage_frames")) {
    shot.footage_frames = whole_number(document.at("footage_frames"), w + ": footage_frames");
    if (shot.footage_frames < 1) throw ShotError(w + ": footage_frames: must be at least 1");
    const int last = shot.first_frame + shot.footage_frames - 1;
    if (shot.frame_end > last) {
      throw ShotError(w + ": frames: [" + std::to_string(shot.frame_begin) + ", " +
                      std::to_string(shot.frame_end) + "] runs past the footage's " +
                      std::to_string(shot.footage_frames) + " images (footage_frames), frames [" +
                      std::to_string(shot.first_frame) + ", " + std::to_string(last) + "]");
    }
  }
  if (document.contains("footage_source")) {
    const json& source = document.at("footage_source");
    if (!source.is_string() || source.get<std::string>().empty()) {
      throw ShotError(w + ": footage_source: must be a file name, got " + describe(source));
    }
    const std::string name = source.get<std::string>();
    shot.footage_source = std::filesystem::absolute(name[0] == '/' ? name : folder_of(w) + name)
                              .lexically_normal()
                              .string();
  }
  if (document.contains("conformed")) {
    const json& c = document.at("conformed");
    const std::string cw = w + ": conformed";
    if (!c.is_object()) throw ShotError(cw + ": must be an object, got " + describe(c));
    if (finite_number(field(c, "rate", cw), cw + ".rate") <= 0) {
      throw ShotError(cw + ".rate: must be > 0");
    }
    if (whole_number(field(c, "frames", cw), cw + ".frames") < 1) {
      throw ShotError(cw + ".frames: must be at least 1");
    }
    if (!field(c, "method", cw).is_string()) {
      throw ShotError(cw + ".method: must be a string, got " + describe(c.at("method")));
    }
    shot.conformed = c;
  }
  if (document.contains("floor")) {
    const json& f = document.at("floor");
    const std::string fw = w + ": floor";
    if (!f.is_object()) throw ShotError(fw + ": must be an object {\"z\": height}, got " + describe(f));
    shot.floor_z = finite_number(field(f, "z", fw), fw + ".z");
    if (std::abs(shot.floor_z) > 1000) throw ShotError(fw + ".z: must be within 1000 m of the origin");
    shot.has_floor = true;
  }
}

// The keyframes: checked field by field, in the range, each frame once, in front of the camera;
// sorted by frame.
static void read_keyframes(const json& document, const std::string& w, Shot& shot) {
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

  read_frames(document, w, shot);
  read_footage_and_camera(document, w, shot);
  read_footage_record(document, w, shot);
  try {
    shot.body = body_from_json(field(document, "body", w));
  } catch (const BodyError& e) {
    throw ShotError(w + ": " + e.what());
  }

  read_keyframes(document, w, shot);
  if (document.contains("solver")) shot.solver_block = document.at("solver");
  resolve_settings(shot, "");  // a bad block is the shot's error, before any work
  return shot;
}

json shot_to_json(const Shot& shot) {
  json keys = json::array();
  for (const Keyframe& k : shot.keyframes) {
    json key = pose_to_json(shot.body, k.pose);
    key["frame"] = k.frame;
    keys.push_back(key);
  }
  json j = {{"format", "kagami-shot/1"},
            {"footage", shot.footage_path},
            {"first_frame", shot.first_frame},
            {"frames", {shot.frame_begin, shot.frame_end}},
            {"fps", shot.fps},
            {"camera", camera_to_json(shot.camera)},
            {"body", body_to_json(shot.body)},
            {"keyframes", keys},
            {"solver", shot.solver_block}};
  if (shot.footage_frames > 0) j["footage_frames"] = shot.footage_frames;
  if (!shot.footage_source.empty()) j["footage_source"] = shot.footage_source;
  if (shot.conformed.is_object()) j["conformed"] = shot.conformed;
  if (shot.has_floor) j["floor"] = {{"z", shot.floor_z}};
  return j;
}

}  // namespace kagami
