// Scales of the torque term, so that alpha weighs every level's joint torques alike.
#include "solve/torque.hpp"

#include <algorithm>

namespace kagami {

TorqueScale torque_scale(const Model& model, int link) {
  // Rest-pose joint positions, then the subtree's mass and reach from the link's joint.
  const int n = model.size();
  std::vector<Eigen::Vector3d> joint(n);
  for (int i = 0; i < n; ++i) {
    const Link& l = model.links[i];
    joint[i] = l.parent < 0 ? Eigen::Vector3d(Eigen::Vector3d::Zero())
                            : Eigen::Vector3d(joint[l.parent] + l.offset);
  }
  double mass = 0, reach = 0;
  for (int i = 0; i < n; ++i) {
    bool in_subtree = false;
    for (int a = i; a >= 0 && !in_subtree; a = model.links[a].parent) in_subtree = a == link;
    if (!in_subtree) continue;
    mass += model.links[i].mass;
    reach = std::max(reach, (joint[i] + model.links[i].tip - joint[link]).norm());
    reach = std::max(reach, (joint[i] - joint[link]).norm());
  }
  const double g = std::max(1.0, model.gravity.norm() > 0 ? model.gravity.norm() : 9.81);
  TorqueScale s;
  s.force = std::max(1e-3, mass * g);
  s.torque = std::max(1e-3, mass * g * std::max(0.05, reach));
  return s;
}

}  // namespace kagami
