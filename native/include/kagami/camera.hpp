// The shot's pinhole camera (DESIGN.md: OpenCV axes, pixel (0,0) = centre of the top-left pixel).
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace kagami {

struct CameraError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Camera {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Matrix4d world_to_camera = Eigen::Matrix4d::Identity();

  // World point -> camera point (x right, y down, z forward), on any scalar (double or Jet).
  template <class T>
  Eigen::Matrix<T, 3, 1> to_camera(const Eigen::Matrix<T, 3, 1>& world) const {
    const Eigen::Matrix<T, 3, 3> R = world_to_camera.topLeftCorner<3, 3>().cast<T>();
    const Eigen::Matrix<T, 3, 1> t = world_to_camera.topRightCorner<3, 1>().cast<T>();
    return R * world + t;
  }

  // Projects a world point to pixels. Returns false (u, v untouched) when the point is not in
  // front of the camera; depth is the camera-space z.
  template <class T>
  bool project(const Eigen::Matrix<T, 3, 1>& world, T* u, T* v, T* depth = nullptr) const {
    const Eigen::Matrix<T, 3, 1> c = to_camera(world);
    if (depth) *depth = c.z();
    if (!(c.z() > T(1e-6))) return false;
    *u = T(fx) * c.x() / c.z() + T(cx);
    *v = T(fy) * c.y() / c.z() + T(cy);
    return true;
  }

  // True when pixel (u, v) lies on the image (pixel centres run 0..width-1, so edges are ±0.5).
  bool in_image(double u, double v) const {
    return u >= -0.5 && v >= -0.5 && u <= width - 0.5 && v <= height - 0.5;
  }

  Eigen::Vector3d position() const;  // camera centre in world coordinates
};

// Reads and validates a camera object; `where` names it in messages ("shot.json: camera").
Camera camera_from_json(const nlohmann::json& j, const std::string& where);
nlohmann::json camera_to_json(const Camera& camera);

}  // namespace kagami
