// What the photometric term (paper eq. 14-15, METHOD.md §4.4) stands on: surface points on each
// link's cylinder, a z-buffer of link ids that decides which are visible, sub-pixel image
// sampling with gradients, and where a link's parent puts it (the cost functors: costs.hpp).
#pragma once

#include <ceres/cubic_interpolation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/spline.hpp"

namespace kagami {

// A point on a link's cylinder surface, relative to the link's joint in the rest pose (world axes
// at rest, i.e. the link frame), with its outward normal.
struct SurfacePoint {
  Eigen::Vector3d rest;
  Eigen::Vector3d normal;
};

// About `per_link` points on every link's cylinder side (rings along the axis, staggered around
// it). Links without length get none.
std::vector<std::vector<SurfacePoint>> link_surface_points(const Model& model, int per_link);

// The camera of pyramid level `level` (each level halves the image as cv::pyrDown does).
Camera pyramid_camera(const Camera& camera, int level);

// Z-buffer of link ids of the cylinder model: per pixel the front-most link (-1: background).
// Two bytes a pixel for the id (a body has far fewer than 32,767 links); the depth is what the
// render leaves, and a store of many frames' buffers may drop it (clear_depth).
struct LinkIdBuffer {
  int width = 0, height = 0;
  std::vector<std::int16_t> id;
  std::vector<float> depth;
  // Frees the depths (the ids stay): for buffers kept per frame that only look up ids.
  void clear_depth() { std::vector<float>().swap(depth); }
  int at(double u, double v) const {
    const int x = static_cast<int>(u + 0.5), y = static_cast<int>(v + 0.5);
    if (x < 0 || y < 0 || x >= width || y >= height) return -1;
    return id[static_cast<size_t>(y) * width + x];
  }
};

// Renders the link-id z-buffer of the posed cylinders (tapered, closed by round ends) seen by
// `camera`; `out` is resized and reused.
void render_link_ids(const Model& model, const Camera& camera, const Kinematics& kin,
                     LinkIdBuffer& out);

// True when surface point `point` of `link`, posed by `kin`, is the front-most surface at its
// pixel (by the z-buffer), faces the camera by at least `min_facing` (cosine), and projects at
// least `margin` pixels inside the image. Fills its pixel position.
bool point_visible(const Model& model, const Camera& camera, const Kinematics& kin,
                   const LinkIdBuffer& ids, int link, const SurfacePoint& point, double min_facing,
                   double margin, double* u = nullptr, double* v = nullptr);

// Sub-pixel sampling of one grey image with gradients, on doubles and Jets (Ceres' Grid2D and
// BiCubicInterpolator). Keeps its own copy of the pixels.
class ImageSampler {
 public:
  explicit ImageSampler(const cv::Mat& grey_float);
  template <class T>
  T sample(const T& u, const T& v) const {
    T value;
    interpolator_.Evaluate(v, u, &value);
    return value;
  }
  int width() const { return image_.cols; }
  int height() const { return image_.rows; }

 private:
  cv::Mat image_;
  ceres::Grid2D<float, 1> grid_;
  ceres::BiCubicInterpolator<ceres::Grid2D<float, 1>> interpolator_;
};

// A link's local rotation from a quaternion-component track value (normalised implicitly by
// rotation_of); a hinge keeps only the rotation about its axis.
template <class T>
Eigen::Matrix<T, 3, 3> track_rotation(const Link& link, const T* q) {
  if (link.joint == JointType::Hinge) {
    const T s = q[1] * link.axis(0) + q[2] * link.axis(1) + q[3] * link.axis(2);
    return rotation_of(
        Eigen::Quaternion<T>(q[0], s * link.axis(0), s * link.axis(1), s * link.axis(2)));
  }
  return rotation_of(Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]));
}

// Where a link's parent puts it at one frame, folded with the camera (both fixed while this
// link's level is solved): camera-space x = rotation * (R_local(q) * point) + translation, i.e.
// rotation = R_cam R_world(parent), translation = R_cam p(link) + t_cam. For the root, rotation
// = R_cam and translation = t_cam, and the root position is added before rotating.
struct LinkBase {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};
LinkBase link_base(const Camera& camera, const Eigen::Matrix3d& parent_rotation,
                   const Eigen::Vector3d& joint);

// One spline segment [t0, t1] evaluated at `frame`.
struct SegmentAt {
  double t0 = 0, t1 = 1, frame = 0;
};

namespace detail {
// Constant matrix times Jet vector without promoting the matrix to Jets.
template <class T>
Eigen::Matrix<T, 3, 1> times(const Eigen::Matrix3d& m, const Eigen::Matrix<T, 3, 1>& x) {
  return Eigen::Matrix<T, 3, 1>(x(0) * m(0, 0) + x(1) * m(0, 1) + x(2) * m(0, 2),
                                x(0) * m(1, 0) + x(1) * m(1, 1) + x(2) * m(1, 2),
                                x(0) * m(2, 0) + x(1) * m(2, 1) + x(2) * m(2, 2));
}
// Pixel of a camera-space point; false when it is not in front of the camera.
template <class T>
bool pixel_of(const Camera& camera, const Eigen::Matrix<T, 3, 1>& c, T* u, T* v) {
  if (!(c(2) > T(1e-6))) return false;
  const T inv = T(1) / c(2);
  *u = c(0) * inv * camera.fx + camera.cx;
  *v = c(1) * inv * camera.fy + camera.cy;
  return true;
}
}  // namespace detail

}  // namespace kagami
