// The motion file (kagami-motion/1): every solved frame's pose with its joints and tips, a report,
// and two optional fields of Kagami's own: per-frame "error" and the solver's "spline".
#pragma once

#include <Eigen/Core>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/pose.hpp"
#include "kagami/spline.hpp"

namespace kagami {

struct MotionError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct MotionFrame {
  int frame = 0;
  Pose pose;
  // World joint positions p(link), one per model link: from the file's "joints" when it has
  // them (as external tools write them), else forward kinematics of the pose.
  std::vector<Eigen::Vector3d> joints;
  double error = std::numeric_limits<double>::quiet_NaN();  // photometric residual, NaN = none
};

struct Motion {
  double fps = 30.0;
  std::vector<MotionFrame> frames;  // increasing frame numbers
  nlohmann::json report = nlohmann::json::object();
  std::optional<MotionSpline> spline;

  // The frame with that number, or nullptr.
  const MotionFrame* find(int frame) const;
};

// Fills every frame's joints by forward kinematics of its pose.
void compute_joints(const Model& model, Motion& motion);

nlohmann::json track_to_json(const HermiteTrack& track);
HermiteTrack track_from_json(const nlohmann::json& j, int dim, const std::string& where);

nlohmann::json motion_to_json(const Model& model, const Motion& motion);
Motion motion_from_json(const Model& model, const nlohmann::json& j, const std::string& where);

// Writes atomically: a temporary file beside `path`, renamed over it once complete, so a
// cancelled or failed write never leaves a half-written motion file.
void write_motion(const std::string& path, const Model& model, const Motion& motion);
Motion read_motion(const std::string& path, const Model& model);

// Writes any JSON document atomically (temporary file + rename); throws MotionError on failure.
void write_json_atomically(const std::string& path, const nlohmann::json& document);
// Reads a JSON document; the error names the file and the parse position.
nlohmann::json read_json_file(const std::string& path);

}  // namespace kagami
