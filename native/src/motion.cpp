// Reading and writing kagami-motion/1 files (DESIGN.md), with Kagami's optional fields.
#include "kagami/motion.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "json_read.hpp"
#include "kagami/atomic_file.hpp"
#include "kagami/kinematics.hpp"

namespace kagami {

namespace {

nlohmann::json vec3(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

Eigen::Vector3d read_vec3(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) throw MotionError(where + ": must be [x, y, z]");
  Eigen::Vector3d p;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) {
      throw MotionError(where + ": must hold finite numbers");
    }
    p[i] = j[i].get<double>();
  }
  return p;
}

// A whole-number JSON value as a frame number; throws when it does not fit an int.
int frame_number(const nlohmann::json& j, const std::string& where) {
  const int64_t n =
      j.is_number_unsigned() && j.get<uint64_t>() > 1000000000u ? INT64_MAX : j.get<int64_t>();
  const bool fits = n >= -1000000000 && n <= 1000000000;
  if (!fits) throw MotionError(where + ": " + j.dump() + " is out of range (at most 10^9)");
  return static_cast<int>(j.get<int64_t>());
}

nlohmann::json matrix_rows(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

Eigen::MatrixXd read_rows(const nlohmann::json& j, int rows, int dim, const std::string& where) {
  if (!j.is_array() || static_cast<int>(j.size()) != rows) {
    throw MotionError(where + ": must have one row per knot (" + std::to_string(rows) + ")");
  }
  Eigen::MatrixXd m(rows, dim);
  for (int r = 0; r < rows; ++r) {
    if (!j[r].is_array() || static_cast<int>(j[r].size()) != dim) {
      throw MotionError(where + "[" + std::to_string(r) + "]: must hold " + std::to_string(dim) +
                        " numbers");
    }
    for (int c = 0; c < dim; ++c) {
      if (!j[r][c].is_number() || !std::isfinite(j[r][c].get<double>())) {
        throw MotionError(where + "[" + std::to_string(r) + "]: must hold finite numbers");
      }
      m(r, c) = j[r][c].get<double>();
    }
  }
  return m;
}

}  // namespace

const MotionFrame* Motion::find(int frame) const {
  // Frames are sorted: binary search.
  auto it = std::lower_bound(frames.begin(), frames.end(), frame,
                             [](const MotionFrame& f, int n) { return f.frame < n; });
  return (it != frames.end() && it->frame == frame) ? &*it : nullptr;
}

void compute_joints(const Model& model, Motion& motion) {
  KinematicsT<double> kin;
  for (auto& f : motion.frames) {
    forward_kinematics(model, f.pose, kin);
    f.joints.assign(kin.joint.begin(), kin.joint.end());
  }
}

nlohmann::json track_to_json(const HermiteTrack& track) {
  return {{"knots", track.knots},
          {"value", matrix_rows(track.value)},
          {"tangent_in", matrix_rows(track.tangent_in)},
          {"tangent_out", matrix_rows(track.tangent_out)}};
}

HermiteTrack track_from_json(const nlohmann::json& j, int dim, const std::string& where) {
  if (!j.is_object() || !j.contains("knots") || !j["knots"].is_array()) {
    throw MotionError(where + ".knots: missing");
  }
  HermiteTrack track;
  for (const auto& k : j["knots"]) {
    if (!k.is_number() || !std::isfinite(k.get<double>())) {
      throw MotionError(where + ".knots: must hold finite numbers");
    }
    const double t = k.get<double>();
    if (!track.knots.empty() && !(t > track.knots.back())) {
      throw MotionError(where + ".knots: must be strictly increasing");
    }
    track.knots.push_back(t);
  }
  const int rows = static_cast<int>(track.knots.size());
  if (rows < 2) throw MotionError(where + ".knots: needs at least two knots");
  for (const char* key : {"value", "tangent_in", "tangent_out"}) {
    if (!j.contains(key)) throw MotionError(where + "." + key + ": missing");
  }
  track.value = read_rows(j["value"], rows, dim, where + ".value");
  track.tangent_in = read_rows(j["tangent_in"], rows, dim, where + ".tangent_in");
  track.tangent_out = read_rows(j["tangent_out"], rows, dim, where + ".tangent_out");
  return track;
}

nlohmann::json motion_to_json(const Model& model, const Motion& motion) {
  nlohmann::json frames = nlohmann::json::array();
  KinematicsT<double> kin;
  for (const auto& f : motion.frames) {
    forward_kinematics(model, f.pose, kin);
    nlohmann::json frame = pose_to_json(model, f.pose);
    frame["frame"] = f.frame;
    nlohmann::json joints = nlohmann::json::object(), tips = nlohmann::json::object();
    for (size_t i = 0; i < model.links.size(); ++i) {
      joints[model.links[i].name] = vec3(kin.joint[i]);
      tips[model.links[i].name] = vec3(kin.tip[i]);
    }
    frame["joints"] = joints;
    frame["tips"] = tips;
    if (std::isfinite(f.error)) frame["error"] = f.error;
    frames.push_back(frame);
  }
  nlohmann::json out = {{"format", "kagami-motion/1"},
                        {"fps", motion.fps},
                        {"frames", frames},
                        {"report", motion.report}};
  if (motion.spline) {
    const MotionSpline& s = *motion.spline;
    nlohmann::json rotations = nlohmann::json::object();
    for (size_t i = 0; i < model.links.size() && i < s.rotation.size(); ++i) {
      if (s.rotation[i].knots.empty()) continue;
      rotations[model.links[i].name] = track_to_json(s.rotation[i]);
    }
    out["spline"] = {{"root_position", track_to_json(s.root_position)}, {"rotations", rotations}};
  }
  return out;
}

Motion motion_from_json(const Model& model, const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw MotionError(where + ": must be a JSON object");
  if (!j.contains("format") || j["format"] != "kagami-motion/1") {
    throw MotionError(where + ".format: must be \"kagami-motion/1\"");
  }
  Motion motion;
  if (j.contains("fps")) {
    if (!j["fps"].is_number() || !(j["fps"].get<double>() > 0) ||
        !std::isfinite(j["fps"].get<double>())) {
      throw MotionError(where + ".fps: must be a positive number");
    }
    motion.fps = j["fps"].get<double>();
  }
  if (!j.contains("frames") || !j["frames"].is_array() || j["frames"].empty()) {
    throw MotionError(where + ".frames: must be a non-empty array");
  }
  KinematicsT<double> kin;
  for (size_t n = 0; n < j["frames"].size(); ++n) {
    const auto& jf = j["frames"][n];
    const std::string fwhere = where + ".frames[" + std::to_string(n) + "]";
    if (!jf.is_object() || !jf.contains("frame") || !jf["frame"].is_number_integer()) {
      throw MotionError(fwhere + ".frame: must be a whole number");
    }
    MotionFrame f;
    f.frame = frame_number(jf["frame"], fwhere + ".frame");
    if (!motion.frames.empty() && f.frame <= motion.frames.back().frame) {
      throw MotionError(fwhere + ".frame: frames must be in increasing order");
    }
    try {
      f.pose = pose_from_json(model, jf, fwhere);
    } catch (const MotionError&) {
      throw;
    } catch (const std::exception& e) {
      throw MotionError(e.what());
    }
    forward_kinematics(model, f.pose, kin);
    f.joints.assign(kin.joint.begin(), kin.joint.end());
    if (jf.contains("joints")) {
      const auto& jj = jf["joints"];
      if (!jj.is_object()) throw MotionError(fwhere + ".joints: must be an object");
      for (size_t i = 0; i < model.links.size(); ++i) {
        const std::string& name = model.links[i].name;
        if (jj.contains(name)) f.joints[i] = read_vec3(jj[name], fwhere + ".joints." + name);
      }
    }
    if (jf.contains("error") && jf["error"].is_number()) f.error = jf["error"].get<double>();
    motion.frames.push_back(std::move(f));
  }
  if (j.contains("report") && j["report"].is_object()) motion.report = j["report"];
  if (j.contains("spline")) {
    const auto& js = j["spline"];
    const std::string swhere = where + ".spline";
    if (!js.is_object() || !js.contains("root_position") || !js.contains("rotations")) {
      throw MotionError(swhere + ": must hold root_position and rotations");
    }
    MotionSpline s;
    s.root_position = track_from_json(js["root_position"], 3, swhere + ".root_position");
    s.rotation.resize(model.links.size());
    for (const auto& item : js["rotations"].items()) {
      const int link = model.find(item.key());
      if (link < 0) throw MotionError(swhere + ".rotations." + item.key() + ": unknown link");
      s.rotation[link] = track_from_json(item.value(), 4, swhere + ".rotations." + item.key());
    }
    motion.spline = std::move(s);
  }
  return motion;
}

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MotionError(path + ": cannot be read (missing or unreadable file)");
  std::stringstream text;
  text << in.rdbuf();
  if (in.bad()) throw MotionError(path + ": cannot be read");
  try {
    return json_read::parse_bounded<MotionError>(text.str(), path);
  } catch (const nlohmann::json::parse_error& e) {
    throw MotionError(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
}

void write_json_atomically(const std::string& path, const nlohmann::json& document) {
  try {
    write_file_atomically(path, document.dump(1) + "\n");
  } catch (const WriteError& e) {
    throw MotionError(e.what());
  }
}

void write_motion(const std::string& path, const Model& model, const Motion& motion) {
  write_json_atomically(path, motion_to_json(model, motion));
}

Motion read_motion(const std::string& path, const Model& model) {
  return motion_from_json(model, read_json_file(path), path);
}

}  // namespace kagami
