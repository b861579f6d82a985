// Poses of the body (root position, root world rotation, local link rotations) and their JSON.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/body.hpp"

namespace kagami {

template <class T>
struct PoseT {
  Eigen::Matrix<T, 3, 1> root_position;
  std::vector<Eigen::Quaternion<T>> rotations;  // size = links; [0] = root world rotation,
};                                              // others local, relative to the rest pose
using Pose = PoseT<double>;

struct PoseError : std::runtime_error {
  using runtime_error::runtime_error;
};

// Tolerance on |q| - 1 for quaternions read from JSON (within it they are normalised).
constexpr double kQuaternionNormTolerance = 1e-3;

Pose identity_pose(const Model&);
// Reads a contract pose object; throws PoseError "<where>: rotations.thigh_l: ..." naming the
// field. Hinge rotations are projected onto the hinge axis, fixed links get the identity.
Pose pose_from_json(const Model&, const nlohmann::json&, const std::string& where);
nlohmann::json pose_to_json(const Model&, const Pose&);  // root_position, root_rotation, rotations
// q has size model.nq (resized if needed); MuJoCo's layout (docs/architecture.md).
void pose_to_q(const Model&, const Pose&, Eigen::VectorXd& q);
Pose q_to_pose(const Model&, const Eigen::VectorXd& q);

// Hinge angle of a rotation about a unit axis (the rotation is projected onto the axis).
double hinge_angle(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& axis);

}  // namespace kagami
