// The torque term (paper eqs. 11-13): joint torques of one link at one frame by inverse dynamics
// of the whole body, the state taken by finite differences over three frames of the spline.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/dynamics.hpp"
#include "kagami/pose.hpp"
#include "kagami/spline.hpp"

namespace kagami {

// Where one frame of one track is, inside a dynamic functor's parameter list: the segment
// [t0, t1] holding `frame` and the indices of its p0, m0, p1, m1 blocks.
struct TrackAt {
  double t0 = 0, t1 = 1, frame = 0;
  int p0 = -1, m0 = -1, p1 = -1, m1 = -1;
};

// Torque of `link` at the middle of three frames: residual = weight * tau(link's dofs), every
// other link moving as in the constant `poses` (the current spline at f-1, f, f+1). For the
// root, the floating base's wrench: pass a model without gravity so that only the inertial part
// (how much effort the motion takes, not the support against gravity) is penalised.
// Parameters: the blocks that `rotation[i]` (and for the root `position[i]`) index.
struct LinkTorqueCost {
  const Model* model;
  int link;
  double H;          // frame interval (s)
  double weight[6];  // per residual: sqrt(alpha) / the torque scale of this link (torque_scale)
  Pose poses[3];
  TrackAt rotation[3], position[3];

  int residual_count() const {
    const Link& l = model->links[link];
    return l.joint == JointType::Free    ? 6
           : l.joint == JointType::Ball  ? 3
           : l.joint == JointType::Hinge ? 1
                                         : 0;
  }

  template <class T>
  bool operator()(T const* const* params, T* residuals) const {
    PoseT<T> pose[3];
    for (int i = 0; i < 3; ++i) {
      pose[i].root_position = poses[i].root_position.cast<T>();
      pose[i].rotations.resize(poses[i].rotations.size());
      for (size_t k = 0; k < poses[i].rotations.size(); ++k) {
        pose[i].rotations[k] = poses[i].rotations[k].cast<T>();
      }
      const TrackAt& r = rotation[i];
      T q[4];
      hermite_segment(r.t0, r.t1, params[r.p0], params[r.m0], params[r.p1], params[r.m1], 4,
                      r.frame, q);
      const Link& l = model->links[link];
      if (l.joint == JointType::Hinge) {
        const T s = q[1] * l.axis(0) + q[2] * l.axis(1) + q[3] * l.axis(2);
        pose[i].rotations[link] =
            Eigen::Quaternion<T>(q[0], s * l.axis(0), s * l.axis(1), s * l.axis(2));
      } else {
        pose[i].rotations[link] = Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]);
      }
      if (l.parent < 0) {
        const TrackAt& p = position[i];
        T x[3];
        hermite_segment(p.t0, p.t1, params[p.p0], params[p.m0], params[p.p1], params[p.m1], 3,
                        p.frame, x);
        pose[i].root_position = Eigen::Matrix<T, 3, 1>(x[0], x[1], x[2]);
      }
    }
    Eigen::Matrix<T, Eigen::Dynamic, 1> q, v, a;
    finite_difference_state(*model, pose[0], pose[1], pose[2], H, q, v, a);
    DynamicsDataT<T> data(*model);
    rnea(*model, data, q, v, a);
    const int iv = model->links[link].idx_v;
    const int n = residual_count();
    for (int k = 0; k < n; ++k) residuals[k] = T(weight[k]) * data.tau(iv + k);
    return true;
  }
};

// The size of `link`'s joint torques when it holds its subtree out horizontally: subtree mass x
// g x the subtree's reach from the joint (rest pose), so that every level's torques weigh alike.
// For the root (floating base), force_scale is the body's weight (its moment uses the torque
// scale).
struct TorqueScale {
  double torque = 1, force = 1;
};
TorqueScale torque_scale(const Model& model, int link);

}  // namespace kagami
