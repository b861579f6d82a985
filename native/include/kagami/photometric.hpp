// The photometric term (paper eq. 14-15, METHOD.md §4.4): surface points on each link's
// cylinder, a z-buffer of link ids that decides which are visible, sub-pixel image sampling with
// gradients, and the Ceres cost functors of brightness constancy along the model's motion.
#pragma once

#include <ceres/cubic_interpolation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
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
struct LinkIdBuffer {
  int width = 0, height = 0;
  std::vector<int> id;
  std::vector<float> depth;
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
// Pixel of a point (in the link's frame) of a non-root link whose rotation track segment is
// (p0, m0, p1, m1).
template <class T>
bool link_point_pixel(const Camera& camera, const Link& link, const LinkBase& base,
                      const SegmentAt& seg, const Eigen::Vector3d& point, const T* p0, const T* m0,
                      const T* p1, const T* m1, T* u, T* v) {
  T q[4];
  hermite_segment(seg.t0, seg.t1, p0, m0, p1, m1, 4, seg.frame, q);
  const Eigen::Matrix<T, 3, 1> local = track_rotation(link, q) * point.cast<T>();
  const Eigen::Matrix<T, 3, 1> c = times(base.rotation, local) + base.translation.cast<T>();
  return pixel_of(camera, c, u, v);
}
// The same for the root: position segment (x0, dx0, x1, dx1), rotation segment (q0 ... dq1).
template <class T>
bool root_point_pixel(const Camera& camera, const LinkBase& base, const SegmentAt& seg,
                      const Eigen::Vector3d& point, const T* x0, const T* dx0, const T* x1,
                      const T* dx1, const T* q0, const T* dq0, const T* q1, const T* dq1, T* u,
                      T* v) {
  T p[3], q[4];
  hermite_segment(seg.t0, seg.t1, x0, dx0, x1, dx1, 3, seg.frame, p);
  hermite_segment(seg.t0, seg.t1, q0, dq0, q1, dq1, 4, seg.frame, q);
  const Eigen::Matrix<T, 3, 3> R = rotation_of(Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]));
  const Eigen::Matrix<T, 3, 1> world =
      Eigen::Matrix<T, 3, 1>(p[0], p[1], p[2]) + R * point.cast<T>();
  const Eigen::Matrix<T, 3, 1> c = times(base.rotation, world) + base.translation.cast<T>();
  return pixel_of(camera, c, u, v);
}
// Pixels of two points at once (two frames of one point, or two points of one frame), for the
// costs that compare them; false when either is not in front of the camera.
template <class T>
bool link_point_pixels(const Camera& camera, const Link& link, const LinkBase& base_a,
                       const SegmentAt& seg_a, const Eigen::Vector3d& point_a,
                       const LinkBase& base_b, const SegmentAt& seg_b,
                       const Eigen::Vector3d& point_b, const T* p0, const T* m0, const T* p1,
                       const T* m1, T* ua, T* va, T* ub, T* vb) {
  return link_point_pixel(camera, link, base_a, seg_a, point_a, p0, m0, p1, m1, ua, va) &&
         link_point_pixel(camera, link, base_b, seg_b, point_b, p0, m0, p1, m1, ub, vb);
}
template <class T>
bool root_point_pixels(const Camera& camera, const LinkBase& base, const SegmentAt& seg_a,
                       const Eigen::Vector3d& point_a, const SegmentAt& seg_b,
                       const Eigen::Vector3d& point_b, const T* x0, const T* dx0, const T* x1,
                       const T* dx1, const T* q0, const T* dq0, const T* q1, const T* dq1, T* ua,
                       T* va, T* ub, T* vb) {
  return root_point_pixel(camera, base, seg_a, point_a, x0, dx0, x1, dx1, q0, dq0, q1, dq1, ua,
                          va) &&
         root_point_pixel(camera, base, seg_b, point_b, x0, dx0, x1, dx1, q0, dq0, q1, dq1, ub, vb);
}
}  // namespace detail

// Brightness constancy along the motion of a non-root link between frames a and b (METHOD.md
// §4.4): residual i_b(u', v') - i_a(u, v) for one surface point, `point_a` / `point_b` the point
// in the link's frame at each frame (its own surface point, or a descendant's carried along
// rigidly while this level is solved). Parameters: the link's rotation-track segment holding
// both frames, p0, m0, p1, m1 (4 each).
struct LinkPairPhotometricCost {
  const Link* link;
  Eigen::Vector3d point_a, point_b;
  LinkBase base_a, base_b;
  SegmentAt seg_a, seg_b;
  const Camera* camera;
  const ImageSampler *image_a, *image_b;

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T u, v, ub, vb;
    if (!detail::link_point_pixels(*camera, *link, base_a, seg_a, point_a, base_b, seg_b, point_b,
                                   p0, m0, p1, m1, &u, &v, &ub, &vb))
      return false;
    residual[0] = image_b->sample(ub, vb) - image_a->sample(u, v);
    return true;
  }
};

// The same tied to a keyframe's appearance: residual i_b(u', v') - target, target being the
// point's intensity in the nearest keyframe's image (the keyframe pose is the artist's, exact),
// which keeps the frame-to-frame term from drifting.
struct LinkAnchorPhotometricCost {
  const Link* link;
  Eigen::Vector3d point_b;
  LinkBase base_b;
  SegmentAt seg_b;
  const Camera* camera;
  const ImageSampler* image_b;
  double target;

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T u, v;
    if (!detail::link_point_pixel(*camera, *link, base_b, seg_b, point_b, p0, m0, p1, m1, &u, &v))
      return false;
    residual[0] = image_b->sample(u, v) - T(target);
    return true;
  }
};

// Root versions: parameters are the root's position segment (3 each), then its rotation
// segment (4 each); the points are in the root's frame.
struct RootPairPhotometricCost {
  Eigen::Vector3d point_a, point_b;
  LinkBase base;  // the camera alone
  SegmentAt seg_a, seg_b;
  const Camera* camera;
  const ImageSampler *image_a, *image_b;

  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    T u, v, ub, vb;
    if (!detail::root_point_pixels(*camera, base, seg_a, point_a, seg_b, point_b, x0, dx0, x1, dx1,
                                   q0, dq0, q1, dq1, &u, &v, &ub, &vb))
      return false;
    residual[0] = image_b->sample(ub, vb) - image_a->sample(u, v);
    return true;
  }
};

struct RootAnchorPhotometricCost {
  Eigen::Vector3d point_b;
  LinkBase base;
  SegmentAt seg_b;
  const Camera* camera;
  const ImageSampler* image_b;
  double target;

  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    T u, v;
    if (!detail::root_point_pixel(*camera, base, seg_b, point_b, x0, dx0, x1, dx1, q0, dq0, q1, dq1,
                                  &u, &v))
      return false;
    residual[0] = image_b->sample(u, v) - T(target);
    return true;
  }
};

// Point tracks from dense optical flow (chained from a keyframe, where the pose is exact): the
// surface point's pixel against its tracked pixel, residual scale * (proj - target) (2 values).
struct LinkTrackCost {
  const Link* link;
  Eigen::Vector3d point_b;
  LinkBase base_b;
  SegmentAt seg_b;
  const Camera* camera;
  double target_u, target_v, scale;

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T u, v;
    if (!detail::link_point_pixel(*camera, *link, base_b, seg_b, point_b, p0, m0, p1, m1, &u, &v))
      return false;
    residual[0] = T(scale) * (u - T(target_u));
    residual[1] = T(scale) * (v - T(target_v));
    return true;
  }
};

struct RootTrackCost {
  Eigen::Vector3d point_b;
  LinkBase base;
  SegmentAt seg_b;
  const Camera* camera;
  double target_u, target_v, scale;

  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    T u, v;
    if (!detail::root_point_pixel(*camera, base, seg_b, point_b, x0, dx0, x1, dx1, q0, dq0, q1, dq1,
                                  &u, &v))
      return false;
    residual[0] = T(scale) * (u - T(target_u));
    residual[1] = T(scale) * (v - T(target_v));
    return true;
  }
};

// Optical flow between consecutive frames as a 2-D velocity of a surface point: residual
// scale * ((pixel_b - pixel_a) - flow), flow the displacement the dense flow gives at the
// point's pixel in frame a (2 values). Same parameters as the pair photometric costs.
struct LinkPairFlowCost {
  const Link* link;
  Eigen::Vector3d point_a, point_b;
  LinkBase base_a, base_b;
  SegmentAt seg_a, seg_b;
  const Camera* camera;
  double flow_u, flow_v, scale;

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T u, v, ub, vb;
    if (!detail::link_point_pixels(*camera, *link, base_a, seg_a, point_a, base_b, seg_b, point_b,
                                   p0, m0, p1, m1, &u, &v, &ub, &vb))
      return false;
    residual[0] = T(scale) * (ub - u - T(flow_u));
    residual[1] = T(scale) * (vb - v - T(flow_v));
    return true;
  }
};

struct RootPairFlowCost {
  Eigen::Vector3d point_a, point_b;
  LinkBase base;
  SegmentAt seg_a, seg_b;
  const Camera* camera;
  double flow_u, flow_v, scale;

  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    T u, v, ub, vb;
    if (!detail::root_point_pixels(*camera, base, seg_a, point_a, seg_b, point_b, x0, dx0, x1, dx1,
                                   q0, dq0, q1, dq1, &u, &v, &ub, &vb))
      return false;
    residual[0] = T(scale) * (ub - u - T(flow_u));
    residual[1] = T(scale) * (vb - v - T(flow_v));
    return true;
  }
};

// The silhouette: a foreground pixel that no link of the model covers pulls the nearest link's
// capsule over it. The capsule of a link (this one or a descendant carried rigidly) is given by
// its joint and tip in this link's frame; residual = max(0, d - radius), d the pixel's distance
// to the projected axis, radius the capsule's projected radius there (from the assignment).
namespace detail {
template <class T>
T uncovered_distance(const T& au, const T& av, const T& bu, const T& bv, double pu, double pv,
                     double radius) {
  const T eu = bu - au, ev = bv - av;
  const T len2 = eu * eu + ev * ev + T(1e-9);
  T t = ((T(pu) - au) * eu + (T(pv) - av) * ev) / len2;
  if (t < T(0)) t = T(0);
  if (t > T(1)) t = T(1);
  const T du = au + t * eu - T(pu), dv = av + t * ev - T(pv);
  const T d = sqrt(du * du + dv * dv + T(1e-6)) - T(radius);
  return d > T(0) ? d : T(0);
}
}  // namespace detail

struct LinkSilhouetteCost {
  const Link* link;
  Eigen::Vector3d a_b, b_b;  // the capsule's ends in the link's frame
  LinkBase base_b;
  SegmentAt seg_b;
  const Camera* camera;
  double pu, pv, radius;

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T au, av, bu, bv;
    if (!detail::link_point_pixels(*camera, *link, base_b, seg_b, a_b, base_b, seg_b, b_b, p0, m0,
                                   p1, m1, &au, &av, &bu, &bv))
      return false;
    residual[0] = detail::uncovered_distance(au, av, bu, bv, pu, pv, radius);
    return true;
  }
};

struct RootSilhouetteCost {
  Eigen::Vector3d a_b, b_b;
  LinkBase base;
  SegmentAt seg_b;
  const Camera* camera;
  double pu, pv, radius;

  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    T au, av, bu, bv;
    if (!detail::root_point_pixels(*camera, base, seg_b, a_b, seg_b, b_b, x0, dx0, x1, dx1, q0, dq0,
                                   q1, dq1, &au, &av, &bu, &bv))
      return false;
    residual[0] = detail::uncovered_distance(au, av, bu, bv, pu, pv, radius);
    return true;
  }
};

// Monocular footage hardly sees depth: keeps a link's far end (and for the root its joint too)
// at the camera depth it has in the keyframe spline, so that the image terms move what they can
// see. residual = weight * (z_camera - target_z) for one point of the link.
struct LinkDepthPriorCost {
  const Link* link;
  Eigen::Vector3d point;
  LinkBase base;
  SegmentAt seg;
  double weight, target_z;

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T q[4];
    hermite_segment(seg.t0, seg.t1, p0, m0, p1, m1, 4, seg.frame, q);
    const Eigen::Matrix<T, 3, 1> local = track_rotation(*link, q) * point.cast<T>();
    const Eigen::Matrix<T, 3, 1> c =
        detail::times(base.rotation, local) + base.translation.cast<T>();
    residual[0] = T(weight) * (c(2) - T(target_z));
    return true;
  }
};

struct RootDepthPriorCost {
  Eigen::Vector3d point;
  LinkBase base;
  SegmentAt seg;
  double weight, target_z;

  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    T p[3], q[4];
    hermite_segment(seg.t0, seg.t1, x0, dx0, x1, dx1, 3, seg.frame, p);
    hermite_segment(seg.t0, seg.t1, q0, dq0, q1, dq1, 4, seg.frame, q);
    const Eigen::Matrix<T, 3, 3> R = rotation_of(Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]));
    const Eigen::Matrix<T, 3, 1> world =
        Eigen::Matrix<T, 3, 1>(p[0], p[1], p[2]) + R * point.cast<T>();
    const Eigen::Matrix<T, 3, 1> c =
        detail::times(base.rotation, world) + base.translation.cast<T>();
    residual[0] = T(weight) * (c(2) - T(target_z));
    return true;
  }
};

// Keeps a free quaternion knot near unit length (the track is normalised on evaluation, so its
// scale is otherwise free): residual weight * (|q|^2 - 1).
struct QuaternionNormCost {
  double weight;
  template <class T>
  bool operator()(const T* q, T* residual) const {
    residual[0] = T(weight) * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - T(1));
    return true;
  }
};

// A joint's rotation kept near the directions its keyframes use (solver setting pose_prior): with
// v the vector part of the unit quaternion, residual[i] = weight_i * (v . axis_i - mean_i) for the
// two axes the keys use least (from their second-moment matrix, their spread giving weight_i).
// The keys' main direction is free: a knee may bend further than any key, not twist.
struct PosePriorCost {
  SegmentAt seg;
  Eigen::Vector3d axis[2];
  double mean[2], weight[2];

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T q[4];
    hermite_segment(seg.t0, seg.t1, p0, m0, p1, m1, 4, seg.frame, q);
    const T inv = T(1) / sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 2; ++i) {
      const T c = (q[1] * axis[i](0) + q[2] * axis[i](1) + q[3] * axis[i](2)) * inv;
      residual[i] = T(weight[i]) * (c - T(mean[i]));
    }
    return true;
  }
};

}  // namespace kagami
