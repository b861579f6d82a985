// Crop geometry of the landmark pass: MediaPipe's rotated square crops, from two points or from
// the keyed rig projected through the shot's camera.
#include <cmath>

#include "blazepose.hpp"
#include "kagami/kinematics.hpp"

namespace kagami::blazepose {

namespace {

// The rig's extent against BlazePose's: its extent point lies this many times the distance from
// the hip centre to the rig's farthest projected joint or tip (measured on the samples' keys,
// docs/landmarks.md).
constexpr double kRigExtentScale = 1.0;

double normalize_angle(double a) { return a - 2 * M_PI * std::floor((a + M_PI) / (2 * M_PI)); }

bool project(const Camera& camera, const Eigen::Vector3d& world, Eigen::Vector2d* pixel) {
  double u, v;
  if (!camera.project(world, &u, &v)) return false;
  *pixel = {u, v};
  return true;
}

// The midpoint of two named links' joints when the body has both, else the fallback point.
Eigen::Vector3d joint_midpoint(const Model& model, const Kinematics& kin, const char* a,
                               const char* b, const Eigen::Vector3d& fallback) {
  const int ia = model.find(a), ib = model.find(b);
  if (ia < 0 || ib < 0) return fallback;
  return 0.5 * (kin.joint[ia] + kin.joint[ib]);
}

}  // namespace

Crop crop_from_points(const Eigen::Vector2d& centre, const Eigen::Vector2d& extent) {
  Crop crop;
  crop.centre = centre;
  crop.size = 2.5 * (extent - centre).norm();
  // Image y points down: the angle of centre -> extent measured upwards, turned to 90 degrees.
  crop.rotation =
      normalize_angle(M_PI / 2 - std::atan2(-(extent.y() - centre.y()), extent.x() - centre.x()));
  return crop;
}

Eigen::Vector2d crop_to_image(const Crop& crop, double x, double y, int input) {
  const double a = (x / input - 0.5) * crop.size, b = (y / input - 0.5) * crop.size;
  const double c = std::cos(crop.rotation), s = std::sin(crop.rotation);
  return crop.centre + Eigen::Vector2d(c * a - s * b, s * a + c * b);
}

cv::Matx23d crop_affine(const Crop& crop, int input) {
  // Input pixel centre i sits at input coordinate i + 0.5.
  const double k = crop.size / input;
  const double c = std::cos(crop.rotation) * k, s = std::sin(crop.rotation) * k;
  const Eigen::Vector2d origin = crop_to_image(crop, 0.5, 0.5, input);
  return cv::Matx23d(c, -s, origin.x(), s, c, origin.y());
}

bool crop_from_pose(const Shot& shot, const Pose& pose, Crop* crop) {
  const Model& model = shot.body;
  Kinematics kin;
  forward_kinematics(model, pose, kin);
  const Eigen::Vector3d hips = joint_midpoint(model, kin, "thigh_l", "thigh_r", kin.joint[0]);
  const Eigen::Vector3d shoulders =
      joint_midpoint(model, kin, "upperarm_l", "upperarm_r", kin.tip[0]);
  Eigen::Vector2d centre, up;
  if (!project(shot.camera, hips, &centre)) return false;
  double reach = 0;
  for (int i = 0; i < model.size(); ++i) {
    for (const Eigen::Vector3d* p : {&kin.joint[i], &kin.tip[i]}) {
      Eigen::Vector2d pixel;
      if (project(shot.camera, *p, &pixel)) reach = std::max(reach, (pixel - centre).norm());
    }
  }
  if (!(reach > 1.0)) return false;
  Eigen::Vector2d direction(0, -1);  // upright when the trunk is seen end-on
  if (project(shot.camera, shoulders, &up) && (up - centre).norm() > 0.1 * reach) {
    direction = (up - centre).normalized();
  }
  *crop = crop_from_points(centre, centre + kRigExtentScale * reach * direction);
  return true;
}

}  // namespace kagami::blazepose
