// The camera model camera_from_person fits, on any scalar (double or ceres::Jet): a pinhole of
// focal length f at the image centre, at (0, 0, h) looking along +Y (seen from above), pitched
// and rolled; and its cost functors: one frame's feet and shoulders points, the shoulders' rise.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <cmath>

namespace kagami::calibrate {

// angles = {pitch, roll} (radians). World-to-camera rotation R = Rz(roll) Rx(-pitch) R0, where
// R0 maps the world's +X, -Z, +Y to the camera's x, y, z (a level camera looking along +Y).
template <class T>
Eigen::Matrix<T, 3, 3> person_camera_rotation(const T* angles) {
  using std::cos;
  using std::sin;
  const T cp = cos(angles[0]), sp = sin(angles[0]);
  const T cr = cos(angles[1]), sr = sin(angles[1]);
  Eigen::Matrix<T, 3, 3> R0, Rx, Rz;
  R0 << T(1), T(0), T(0), T(0), T(0), T(-1), T(0), T(1), T(0);
  Rx << T(1), T(0), T(0), T(0), cp, sp, T(0), -sp, cp;
  Rz << cr, -sr, T(0), sr, cr, T(0), T(0), T(0), T(1);
  return Rz * Rx * R0;
}

// The pixel of world point (ground[0], ground[1], z) seen by the camera (focal, angles, height)
// with the principal point (cx, cy). False when the point is behind the camera.
template <class T>
bool project_person_point(const T* focal, const T* angles, const T* height, const T* ground,
                          double z, double cx, double cy, T* uv) {
  const Eigen::Matrix<T, 3, 3> R = person_camera_rotation(angles);
  const Eigen::Matrix<T, 3, 1> d(ground[0], ground[1], T(z) - height[0]);
  const Eigen::Matrix<T, 3, 1> c = R * d;
  if (!(c.z() > T(1e-6))) return false;
  uv[0] = focal[0] * c.x() / c.z() + T(cx);
  uv[1] = focal[0] * c.y() / c.z() + T(cy);
  return true;
}

// One frame: its feet point at height z_feet and shoulders point at z_top + ground[2] above the
// person's ground position (ground[0], ground[1]), against their pixels; residuals in units of
// sigma (pixels). ground[2] is how much higher the shoulders are in this frame than on average.
struct PersonFrameCost {
  PersonFrameCost(const Eigen::Vector2d& feet, const Eigen::Vector2d& top, double z_feet,
                  double z_top, double cx, double cy, double sigma)
      : feet(feet), top(top), z_feet(z_feet), z_top(z_top), cx(cx), cy(cy), sigma(sigma) {}

  template <class T>
  bool operator()(const T* focal, const T* angles, const T* height, const T* ground,
                  T* residuals) const {
    T uv[2];
    if (!project_person_point(focal, angles, height, ground, z_feet, cx, cy, uv)) return false;
    residuals[0] = (uv[0] - feet.x()) / sigma;
    residuals[1] = (uv[1] - feet.y()) / sigma;
    // The shoulders ground[2] higher: the camera as much lower.
    const T lowered = height[0] - ground[2];
    if (!project_person_point(focal, angles, &lowered, ground, z_top, cx, cy, uv)) return false;
    residuals[2] = (uv[0] - top.x()) / sigma;
    residuals[3] = (uv[1] - top.y()) / sigma;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& feet, const Eigen::Vector2d& top,
                                     double z_feet, double z_top, double cx, double cy,
                                     double sigma) {
    return new ceres::AutoDiffCostFunction<PersonFrameCost, 4, 1, 2, 1, 3>(
        new PersonFrameCost(feet, top, z_feet, z_top, cx, cy, sigma));
  }

  Eigen::Vector2d feet, top;
  double z_feet, z_top, cx, cy, sigma;
};

// The shoulders' height in a frame against their average: its spread (m) while walking.
struct ShoulderHeightPrior {
  explicit ShoulderHeightPrior(double sigma) : sigma(sigma) {}
  template <class T>
  bool operator()(const T* ground, T* residual) const {
    residual[0] = ground[2] / sigma;
    return true;
  }
  static ceres::CostFunction* Create(double sigma) {
    return new ceres::AutoDiffCostFunction<ShoulderHeightPrior, 1, 3>(
        new ShoulderHeightPrior(sigma));
  }
  double sigma;
};

}  // namespace kagami::calibrate
