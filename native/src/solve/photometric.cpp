// Surface sampling, the link-id z-buffer (paper: depth ordering of the cylinder model) and image
// sampling for the photometric term.
#include "solve/photometric.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kagami {

std::vector<std::vector<SurfacePoint>> link_surface_points(const Model& model, int per_link) {
  std::vector<std::vector<SurfacePoint>> points(model.size());
  for (int l = 0; l < model.size(); ++l) {
    const Link& link = model.links[l];
    const double length = link.tip.norm();
    if (length < 1e-6 || per_link <= 0) continue;
    const Eigen::Vector3d axis = link.tip / length;
    // Two unit vectors across the axis.
    Eigen::Vector3d e1 = axis.unitOrthogonal();
    Eigen::Vector3d e2 = axis.cross(e1);
    // Rings along the axis, about as many as the cylinder's length over its circumference asks.
    const double mean_radius = 0.5 * (link.radius_joint + link.radius_tip);
    const double aspect = length / std::max(1e-6, 2 * M_PI * mean_radius);
    int rings = std::max(2, static_cast<int>(std::lround(std::sqrt(per_link * aspect))));
    rings = std::min(rings, per_link / 3);
    rings = std::max(rings, 1);
    const int around = std::max(3, per_link / rings);
    const double slope = (link.radius_joint - link.radius_tip) / length;
    for (int j = 0; j < rings; ++j) {
      const double s = (j + 0.5) / rings;
      const double r = link.radius_joint + s * (link.radius_tip - link.radius_joint);
      for (int i = 0; i < around; ++i) {
        const double phi = 2 * M_PI * (i + 0.5 * (j % 2)) / around;
        const Eigen::Vector3d radial = std::cos(phi) * e1 + std::sin(phi) * e2;
        SurfacePoint p;
        p.rest = s * link.tip + r * radial;
        p.normal = (radial + slope * axis).normalized();
        points[l].push_back(p);
      }
    }
  }
  return points;
}

Camera pyramid_camera(const Camera& camera, int level) {
  Camera c = camera;
  for (int i = 0; i < level; ++i) {
    // cv::pyrDown: coarse pixel i is centred on fine coordinate 2 i + 0.5.
    c.width = (c.width + 1) / 2;
    c.height = (c.height + 1) / 2;
    c.fx *= 0.5;
    c.fy *= 0.5;
    c.cx = (c.cx - 0.5) * 0.5;
    c.cy = (c.cy - 0.5) * 0.5;
  }
  return c;
}

void render_link_ids(const Model& model, const Camera& camera, const Kinematics& kin,
                     LinkIdBuffer& out) {
  if (model.size() > 32767) throw std::invalid_argument("render_link_ids: more than 32767 links");
  out.width = camera.width;
  out.height = camera.height;
  const size_t n = static_cast<size_t>(out.width) * out.height;
  out.id.assign(n, -1);
  out.depth.assign(n, std::numeric_limits<float>::infinity());
  for (int l = 0; l < model.size(); ++l) {
    const Link& link = model.links[l];
    const Eigen::Vector3d a = camera.to_camera(kin.joint[l]);
    const Eigen::Vector3d b = camera.to_camera(kin.tip[l]);
    const double r0 = link.radius_joint, r1 = link.radius_tip;
    const double rmax = std::max(r0, r1);
    if (a.z() <= rmax && b.z() <= rmax) continue;  // behind the camera
    // Bounding box of the projected capsule: project the ends and widen by the radius.
    double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
    for (const Eigen::Vector3d& e : {a, b}) {
      const double z = std::max(e.z(), 0.05);
      const double u = camera.fx * e.x() / z + camera.cx, v = camera.fy * e.y() / z + camera.cy;
      const double ru = camera.fx * rmax / z * 1.5 + 1, rv = camera.fy * rmax / z * 1.5 + 1;
      umin = std::min(umin, u - ru);
      umax = std::max(umax, u + ru);
      vmin = std::min(vmin, v - rv);
      vmax = std::max(vmax, v + rv);
    }
    const int x0 = std::max(0, static_cast<int>(std::floor(umin)));
    const int x1 = std::min(out.width - 1, static_cast<int>(std::ceil(umax)));
    const int y0 = std::max(0, static_cast<int>(std::floor(vmin)));
    const int y1 = std::min(out.height - 1, static_cast<int>(std::ceil(vmax)));
    const Eigen::Vector3d e = b - a;
    const double ee = e.dot(e);
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        // The ray through the pixel centre, d = ((x-cx)/fx, (y-cy)/fy, 1).
        const Eigen::Vector3d d((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1.0);
        // Closest points of the ray s d and the axis a + t e, t clamped to [0, 1].
        const double dd = d.dot(d), de = d.dot(e), da = d.dot(a), ea = e.dot(a);
        const double den = dd * ee - de * de;
        double t = den > 1e-12 ? (de * da - dd * ea) / den : 0.0;
        t = std::clamp(t, 0.0, 1.0);
        const Eigen::Vector3d c = a + t * e;
        const double s = d.dot(c) / dd;
        if (s <= 0) continue;
        const double dist2 = (s * d - c).squaredNorm();
        const double r = r0 + t * (r1 - r0);
        if (dist2 >= r * r) continue;
        // Front surface: back along the ray from the closest point by the chord half-length.
        const double depth = (s - std::sqrt((r * r - dist2) / dd)) * d.z();
        const size_t k = static_cast<size_t>(y) * out.width + x;
        if (depth < out.depth[k]) {
          out.depth[k] = static_cast<float>(depth);
          out.id[k] = static_cast<std::int16_t>(l);
        }
      }
    }
  }
}

bool point_visible(const Model& model, const Camera& camera, const Kinematics& kin,
                   const LinkIdBuffer& ids, int link, const SurfacePoint& point, double min_facing,
                   double margin, double* u_out, double* v_out) {
  (void)model;
  const Eigen::Matrix3d& R = kin.rotation[link];
  const Eigen::Vector3d x = kin.joint[link] + R * point.rest;
  const Eigen::Vector3d n = R * point.normal;
  const Eigen::Vector3d to_camera = (camera.position() - x).normalized();
  if (n.dot(to_camera) < min_facing) return false;
  double u, v;
  if (!camera.project(x, &u, &v)) return false;
  if (u < margin || v < margin || u > camera.width - 1 - margin || v > camera.height - 1 - margin)
    return false;
  if (ids.at(u, v) != link) return false;
  if (u_out) *u_out = u;
  if (v_out) *v_out = v;
  return true;
}

ImageSampler::ImageSampler(const cv::Mat& grey_float)
    : image_(grey_float.isContinuous() ? grey_float.clone() : grey_float.clone()),
      grid_(image_.ptr<float>(), 0, image_.rows, 0, image_.cols),
      interpolator_(grid_) {
  CV_Assert(image_.type() == CV_32F);
}

}  // namespace kagami

namespace kagami {

LinkBase link_base(const Camera& camera, const Eigen::Matrix3d& parent_rotation,
                   const Eigen::Vector3d& joint) {
  const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d tc = camera.world_to_camera.topRightCorner<3, 1>();
  LinkBase b;
  b.rotation = Rc * parent_rotation;
  b.translation = Rc * joint + tc;
  return b;
}

}  // namespace kagami
