// Reading, validating and writing the shot's pinhole camera.
#include "kagami/camera.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <sstream>

namespace kagami {

namespace {

double number_field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.contains(key)) throw CameraError(where + "." + key + ": missing");
  const auto& value = j.at(key);
  if (!value.is_number()) throw CameraError(where + "." + key + ": must be a number");
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw CameraError(where + "." + key + ": must be finite");
  return x;
}

int size_field(const nlohmann::json& j, const char* key, const std::string& where) {
  const double x = number_field(j, key, where);
  if (x < 1 || x != std::floor(x)) {
    throw CameraError(where + "." + key + ": must be a positive whole number of pixels");
  }
  return static_cast<int>(x);
}

}  // namespace

Eigen::Vector3d Camera::position() const {
  const Eigen::Matrix3d R = world_to_camera.topLeftCorner<3, 3>();
  return -R.transpose() * world_to_camera.topRightCorner<3, 1>();
}

Camera camera_from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw CameraError(where + ": must be an object");
  static const char* known[] = {"width", "height", "fx", "fy", "cx", "cy", "world_to_camera"};
  for (const auto& item : j.items()) {
    bool ok = false;
    for (const char* k : known) ok = ok || item.key() == k;
    if (!ok) throw CameraError(where + "." + item.key() + ": unknown field");
  }
  Camera cam;
  cam.width = size_field(j, "width", where);
  cam.height = size_field(j, "height", where);
  cam.fx = number_field(j, "fx", where);
  cam.fy = number_field(j, "fy", where);
  cam.cx = number_field(j, "cx", where);
  cam.cy = number_field(j, "cy", where);
  if (cam.fx <= 0) throw CameraError(where + ".fx: focal length must be positive");
  if (cam.fy <= 0) throw CameraError(where + ".fy: focal length must be positive");

  const std::string mwhere = where + ".world_to_camera";
  if (!j.contains("world_to_camera")) throw CameraError(mwhere + ": missing");
  const auto& m = j.at("world_to_camera");
  if (!m.is_array() || m.size() != 4) throw CameraError(mwhere + ": must be 4 rows of 4 numbers");
  for (int r = 0; r < 4; ++r) {
    if (!m[r].is_array() || m[r].size() != 4) {
      throw CameraError(mwhere + ": must be 4 rows of 4 numbers");
    }
    for (int c = 0; c < 4; ++c) {
      if (!m[r][c].is_number() || !std::isfinite(m[r][c].get<double>())) {
        throw CameraError(mwhere + "[" + std::to_string(r) + "][" + std::to_string(c) +
                          "]: must be a finite number");
      }
      cam.world_to_camera(r, c) = m[r][c].get<double>();
    }
  }
  const Eigen::Matrix3d R = cam.world_to_camera.topLeftCorner<3, 3>();
  const double orthogonality = (R * R.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-4 || R.determinant() < 0) {
    std::ostringstream msg;
    msg << mwhere << ": the 3x3 part must be a rotation (|R Rt - I| = " << orthogonality
        << ", det = " << R.determinant() << ")";
    throw CameraError(msg.str());
  }
  const Eigen::RowVector4d last = cam.world_to_camera.row(3);
  if ((last - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) {
    throw CameraError(mwhere + ": the last row must be [0, 0, 0, 1]");
  }
  return cam;
}

nlohmann::json camera_to_json(const Camera& cam) {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    m.push_back({cam.world_to_camera(r, 0), cam.world_to_camera(r, 1), cam.world_to_camera(r, 2),
                 cam.world_to_camera(r, 3)});
  }
  return {{"width", cam.width}, {"height", cam.height}, {"fx", cam.fx}, {"fy", cam.fy},
          {"cx", cam.cx},       {"cy", cam.cy},         {"world_to_camera", m}};
}

}  // namespace kagami
