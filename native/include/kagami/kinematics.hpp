// Forward kinematics: world frames, joint and tip positions of every link for a pose.
// Templated on the scalar so the same code runs on double and on ceres::Jet.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <stdexcept>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/pose.hpp"

namespace kagami {

template <class T>
struct KinematicsT {                               // world frames of every link
  std::vector<Eigen::Matrix<T, 3, 3>> rotation;    // R_world(link)
  std::vector<Eigen::Matrix<T, 3, 1>> joint, tip;  // p(link), p(link) + R_world(link) tip
};
using Kinematics = KinematicsT<double>;

// Rotation matrix of a quaternion that need not be unit: R(q / |q|), without a square root
// (smooth for Jets).
template <class T>
Eigen::Matrix<T, 3, 3> rotation_of(const Eigen::Quaternion<T>& q) {
  const T w = q.w(), x = q.x(), y = q.y(), z = q.z();
  const T s = T(2) / (w * w + x * x + y * y + z * z);
  const T xs = x * s, ys = y * s, zs = z * s;
  const T wx = w * xs, wy = w * ys, wz = w * zs;
  const T xx = x * xs, xy = x * ys, xz = x * zs;
  const T yy = y * ys, yz = y * zs, zz = z * zs;
  Eigen::Matrix<T, 3, 3> r;
  r(0, 0) = T(1) - (yy + zz);
  r(0, 1) = xy - wz;
  r(0, 2) = xz + wy;
  r(1, 0) = xy + wz;
  r(1, 1) = T(1) - (xx + zz);
  r(1, 2) = yz - wx;
  r(2, 0) = xz - wy;
  r(2, 1) = yz + wx;
  r(2, 2) = T(1) - (xx + yy);
  return r;
}

// Fills out (resized to the number of links, reusing its storage) with R_world, p(link) and the
// cylinder tips, following the contract: R_world(link) = R_world(parent) R_local(link),
// p(link) = p(parent) + R_world(parent) offset(link). pose.rotations must have one entry per link.
template <class T>
void forward_kinematics(const Model& model, const PoseT<T>& pose, KinematicsT<T>& out) {
  const int n = model.size();
  if (static_cast<int>(pose.rotations.size()) != n)
    throw std::invalid_argument("forward_kinematics: pose has " +
                                std::to_string(pose.rotations.size()) + " rotations, body has " +
                                std::to_string(n) + " links");
  out.rotation.resize(n);
  out.joint.resize(n);
  out.tip.resize(n);
  for (int i = 0; i < n; ++i) {
    const Link& link = model.links[i];
    const Eigen::Matrix<T, 3, 3> local = rotation_of(pose.rotations[i]);
    if (link.parent < 0) {
      out.rotation[i] = local;
      out.joint[i] = pose.root_position;
    } else {
      const int p = link.parent;
      out.rotation[i] = out.rotation[p] * local;
      out.joint[i] = out.joint[p] + out.rotation[p] * link.offset.template cast<T>();
    }
    out.tip[i] = out.joint[i] + out.rotation[i] * link.tip.template cast<T>();
  }
}

}  // namespace kagami
