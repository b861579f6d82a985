// Poses: the contract JSON form (root_position, root_rotation, rotations {name: [w,x,y,z]}) and
// MuJoCo-style generalised coordinates q.
#include "kagami/pose.hpp"

#include <cmath>

#include "json_read.hpp"

namespace kagami {

namespace {

using nlohmann::json;

using json_read::describe;
using json_read::fmt;

[[noreturn]] void fail(const std::string& where, const std::string& field,
                       const std::string& what) {
  json_read::fail<PoseError>(where, field, what);
}

double read_number(const json& j, const std::string& where, const std::string& field) {
  return json_read::read_number<PoseError>(j, where, field);
}

Eigen::Quaterniond read_quaternion(const json& j, const std::string& where,
                                   const std::string& field) {
  if (!j.is_array() || j.size() != 4)
    fail(where, field, "must be a quaternion [w, x, y, z], got " + describe(j));
  double c[4];
  for (int k = 0; k < 4; ++k)
    c[k] = read_number(j[k], where, field + "[" + std::to_string(k) + "]");
  Eigen::Quaterniond q(c[0], c[1], c[2], c[3]);
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > kQuaternionNormTolerance)
    fail(where, field,
         "quaternion norm " + fmt(norm) + " is not 1 (tolerance " + fmt(kQuaternionNormTolerance) +
             ")");
  q.coeffs() /= norm;
  return q;
}

json quaternion_json(const Eigen::Quaterniond& q) {
  return json::array({q.w(), q.x(), q.y(), q.z()});
}

// The rotation a joint can actually make: hinges keep their axis part, fixed joints nothing.
Eigen::Quaterniond project_to_joint(const Link& link, const Eigen::Quaterniond& q) {
  switch (link.joint) {
    case JointType::Hinge:
      return Eigen::Quaterniond(Eigen::AngleAxisd(hinge_angle(q, link.axis), link.axis));
    case JointType::Fixed:
      return Eigen::Quaterniond::Identity();
    default:
      return q;
  }
}

}  // namespace

double hinge_angle(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& axis) {
  // Swing-twist decomposition: the twist about the axis is (w, (v.u) u), normalised; its angle
  // 2 atan2(v.u, w), taken with w >= 0 so it lies in [-pi, pi].
  double w = rotation.w();
  double s = rotation.vec().dot(axis);
  if (w < 0) {
    w = -w;
    s = -s;
  }
  return 2.0 * std::atan2(s, w);
}

Pose identity_pose(const Model& model) {
  Pose pose;
  pose.root_position = model.rest_root_position;
  pose.rotations.assign(model.links.size(), Eigen::Quaterniond::Identity());
  return pose;
}

Pose pose_from_json(const Model& model, const json& j, const std::string& where) {
  if (!j.is_object()) throw PoseError(where + ": must be a pose object, got " + describe(j));
  Pose pose = identity_pose(model);
  auto rp = j.find("root_position");
  if (rp == j.end()) fail(where, "root_position", "missing");
  pose.root_position = json_read::read_vec3<PoseError>(*rp, where, "root_position");
  auto rr = j.find("root_rotation");
  if (rr == j.end()) fail(where, "root_rotation", "missing");
  if (!model.links.empty()) pose.rotations[0] = read_quaternion(*rr, where, "root_rotation");
  if (auto rot = j.find("rotations"); rot != j.end()) {
    if (!rot->is_object())
      fail(where, "rotations", "must be an object {link: [w, x, y, z]}, got " + describe(*rot));
    for (auto it = rot->begin(); it != rot->end(); ++it) {
      const std::string field = "rotations." + it.key();
      const int i = model.find(it.key());
      if (i < 0) fail(where, field, "unknown link '" + it.key() + "'");
      if (model.links[i].parent < 0)
        fail(where, field, "'" + it.key() + "' is the root: its rotation is root_rotation");
      pose.rotations[i] =
          project_to_joint(model.links[i], read_quaternion(it.value(), where, field));
    }
  }
  return pose;
}

json pose_to_json(const Model& model, const Pose& pose) {
  json j;
  j["root_position"] =
      json::array({pose.root_position(0), pose.root_position(1), pose.root_position(2)});
  j["root_rotation"] = quaternion_json(pose.rotations.empty() ? Eigen::Quaterniond::Identity()
                                                              : pose.rotations[0].normalized());
  json rotations = json::object();
  for (size_t i = 1; i < model.links.size() && i < pose.rotations.size(); ++i)
    rotations[model.links[i].name] = quaternion_json(pose.rotations[i].normalized());
  j["rotations"] = rotations;
  return j;
}

void pose_to_q(const Model& model, const Pose& pose, Eigen::VectorXd& q) {
  if (pose.rotations.size() != model.links.size())
    throw std::invalid_argument("pose_to_q: pose has " + std::to_string(pose.rotations.size()) +
                                " rotations, body has " + std::to_string(model.links.size()) +
                                " links");
  if (q.size() != model.nq) q.resize(model.nq);
  for (size_t i = 0; i < model.links.size(); ++i) {
    const Link& link = model.links[i];
    const Eigen::Quaterniond r = pose.rotations[i].normalized();
    const int iq = link.idx_q;
    switch (link.joint) {
      case JointType::Free:
        q.segment<3>(iq) = pose.root_position;
        q(iq + 3) = r.w();
        q(iq + 4) = r.x();
        q(iq + 5) = r.y();
        q(iq + 6) = r.z();
        break;
      case JointType::Ball:
        q(iq) = r.w();
        q(iq + 1) = r.x();
        q(iq + 2) = r.y();
        q(iq + 3) = r.z();
        break;
      case JointType::Hinge:
        q(iq) = hinge_angle(r, link.axis);
        break;
      case JointType::Fixed:
        break;
    }
  }
}

Pose q_to_pose(const Model& model, const Eigen::VectorXd& q) {
  if (q.size() != model.nq)
    throw std::invalid_argument("q_to_pose: q has size " + std::to_string(q.size()) +
                                ", the body's nq is " + std::to_string(model.nq));
  Pose pose = identity_pose(model);
  for (size_t i = 0; i < model.links.size(); ++i) {
    const Link& link = model.links[i];
    const int iq = link.idx_q;
    switch (link.joint) {
      case JointType::Free:
        pose.root_position = q.segment<3>(iq);
        pose.rotations[i] =
            Eigen::Quaterniond(q(iq + 3), q(iq + 4), q(iq + 5), q(iq + 6)).normalized();
        break;
      case JointType::Ball:
        pose.rotations[i] = Eigen::Quaterniond(q(iq), q(iq + 1), q(iq + 2), q(iq + 3)).normalized();
        break;
      case JointType::Hinge:
        pose.rotations[i] = Eigen::Quaterniond(Eigen::AngleAxisd(q(iq), link.axis));
        break;
      case JointType::Fixed:
        pose.rotations[i].setIdentity();
        break;
    }
  }
  return pose;
}

}  // namespace kagami
