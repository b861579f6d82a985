// Costs of the joint refinement (solver setting joint_iterations): a surface point's pixel as a
// function of the spline segments of every link on its chain from the root, so that all links
// move together (the level-by-level pass holds a link's ancestors fixed and carries its
// descendants rigidly).
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/photometric.hpp"
#include "kagami/spline.hpp"

namespace kagami {

// One frame of a chain root ... link: which parameter blocks of the cost hold each spline
// segment. pos: the root position segment (x0, dx0, x1, dx1); rot[j]: chain link j's rotation
// segment (p0, m0, p1, m1), or all -1 when the link's joint is fixed (its track does not move:
// fixed_q holds its value at the frame).
struct ChainFrame {
  std::vector<int> chain;  // link indices, root first
  SegmentAt seg;
  std::array<int, 4> pos{{-1, -1, -1, -1}};
  std::vector<std::array<int, 4>> rot;
  std::vector<Eigen::Vector4d> fixed_q;
};

// Adds parameter blocks to a cost's list without repeating one (frames of one segment share
// them); returns the block's index.
struct ChainBlocks {
  std::vector<double*> blocks;
  std::vector<int> sizes;
  int index_of(double* p, int size) {
    for (size_t i = 0; i < blocks.size(); ++i)
      if (blocks[i] == p) return static_cast<int>(i);
    blocks.push_back(p);
    sizes.push_back(size);
    return static_cast<int>(blocks.size()) - 1;
  }
};

// Camera-space position of `point` (in the frame of the chain's last link) at one frame.
template <class T>
Eigen::Matrix<T, 3, 1> chain_camera_point(const Model& model, const Camera& camera,
                                          const ChainFrame& cf, const Eigen::Vector3d& point,
                                          T const* const* params) {
  Eigen::Matrix<T, 3, 3> R = Eigen::Matrix<T, 3, 3>::Identity();
  Eigen::Matrix<T, 3, 1> p = Eigen::Matrix<T, 3, 1>::Zero();
  T x[4];
  for (size_t j = 0; j < cf.chain.size(); ++j) {
    const Link& link = model.links[cf.chain[j]];
    Eigen::Matrix<T, 3, 3> local;
    if (cf.rot[j][0] < 0) {
      const Eigen::Vector4d& q = cf.fixed_q[j];
      local = rotation_of(Eigen::Quaternion<T>(T(q(0)), T(q(1)), T(q(2)), T(q(3))));
    } else {
      hermite_segment(cf.seg.t0, cf.seg.t1, params[cf.rot[j][0]], params[cf.rot[j][1]],
                      params[cf.rot[j][2]], params[cf.rot[j][3]], 4, cf.seg.frame, x);
      local = track_rotation(link, x);
    }
    if (j == 0) {
      T r[3];
      hermite_segment(cf.seg.t0, cf.seg.t1, params[cf.pos[0]], params[cf.pos[1]],
                      params[cf.pos[2]], params[cf.pos[3]], 3, cf.seg.frame, r);
      p = Eigen::Matrix<T, 3, 1>(r[0], r[1], r[2]);
      R = local;
    } else {
      p = p + R * link.offset.cast<T>();
      R = R * local;
    }
  }
  const Eigen::Matrix<T, 3, 1> world = p + R * point.cast<T>();
  const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d tc = camera.world_to_camera.topRightCorner<3, 1>();
  return detail::times(Rc, world) + tc.cast<T>();
}

// A point track: the point's pixel against the flow's target (full-resolution pixels via scale).
struct ChainTrackCost {
  const Model* model;
  const Camera* camera;
  ChainFrame frame;
  Eigen::Vector3d point;
  double target_u, target_v, scale;

  template <class T>
  bool operator()(T const* const* params, T* residual) const {
    T u, v;
    if (!detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame, point, params), &u,
                          &v))
      return false;
    residual[0] = T(scale) * (u - T(target_u));
    residual[1] = T(scale) * (v - T(target_v));
    return true;
  }
};

// Frame-to-frame optical flow: the point's pixel motion from frame a to b against the flow's.
struct ChainFlowCost {
  const Model* model;
  const Camera* camera;
  ChainFrame frame_a, frame_b;
  Eigen::Vector3d point;
  double flow_u, flow_v, scale;

  template <class T>
  bool operator()(T const* const* params, T* residual) const {
    T ua, va, ub, vb;
    if (!detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame_a, point, params),
                          &ua, &va) ||
        !detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame_b, point, params),
                          &ub, &vb))
      return false;
    residual[0] = T(scale) * (ub - ua - T(flow_u));
    residual[1] = T(scale) * (vb - va - T(flow_v));
    return true;
  }
};

// Brightness of the point at a frame against a target intensity (a keyframe's appearance; used
// when joint_anchor is set).
struct ChainAnchorCost {
  const Model* model;
  const Camera* camera;
  ChainFrame frame;
  Eigen::Vector3d point;
  const ImageSampler* image;
  double target;

  template <class T>
  bool operator()(T const* const* params, T* residual) const {
    T u, v;
    if (!detail::pixel_of(*camera, chain_camera_point(*model, *camera, frame, point, params), &u,
                          &v))
      return false;
    residual[0] = image->sample(u, v) - T(target);
    return true;
  }
};

}  // namespace kagami
