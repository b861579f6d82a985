// The body model: a tree of rigid cylinder links with their joints, masses and inertias.
// Pinocchio-style: algorithms read a Model and never modify it (see docs/dynamics.md).
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace kagami {

template <class T>
using VectorX = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <class T>
using Vector3 = Eigen::Matrix<T, 3, 1>;
template <class T>
using Matrix3 = Eigen::Matrix<T, 3, 3>;

enum class JointType { Free, Ball, Hinge, Fixed };  // the root is always Free (floating base)

struct Link {
  std::string name;
  int parent = -1;  // -1 for the root; parents come before children
  Eigen::Vector3d offset =
      Eigen::Vector3d::Zero();  // joint relative to parent's joint, rest, world axes
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();  // far end of the cylinder relative to the joint
  double radius_joint = 0, radius_tip = 0;
  double mass = 0;  // kg (from the file, or volume x density 1000 kg/m^3)
  Eigen::Vector3d com =
      Eigen::Vector3d::Zero();  // centre of mass relative to the joint, link frame
  Eigen::Matrix3d inertia =
      Eigen::Matrix3d::Zero();  // about the com, link frame (= world axes at rest)
  JointType joint = JointType::Ball;
  Eigen::Vector3d axis =
      Eigen::Vector3d::UnitX();  // unit hinge axis in the link frame (hinge only)
  int level = 0;                 // tree depth: root 0, its children 1, ...
  int idx_q = 0, idx_v = 0;      // first index of this joint's coordinates in q and v
  bool mass_given = false;       // true when "mass" came from the file (kept by body_to_json)
};

struct Model {
  std::vector<Link> links;
  int nq = 0, nv = 0;
  Eigen::Vector3d gravity{0, 0, -9.81};
  // World position of the root's joint in the rest pose (identity_pose): the body's optional
  // "rest_root_position", else above the origin with the lowest rest joint or tip at z = 0
  // (the add-on's rule, addon/kagami/core/pose_math.py).
  Eigen::Vector3d rest_root_position = Eigen::Vector3d::Zero();
  bool rest_root_given = false;
  // The tree's topology, computed once by finalize_model (Pinocchio's supports and subtrees):
  // supports[l] the links from the root to l, subtrees[l] l and its descendants, both in index
  // order; leaf[l] when no link has l as its parent.
  std::vector<std::vector<int>> supports, subtrees;
  std::vector<char> leaf;
  // True when link d is l or one of its descendants.
  bool in_subtree(int d, int l) const;
  int find(const std::string& name) const;  // -1 when absent
  int max_level() const;
  int size() const { return static_cast<int>(links.size()); }
};

struct BodyError : std::runtime_error {
  using runtime_error::runtime_error;
};

// Density used when a link has no "mass" (kg/m^3).
constexpr double kBodyDensity = 1000.0;

// Reads and validates a "body" object ({"links": [...]}); throws BodyError whose message names
// the link and the field ("body: links[3] 'forearm_l': radius: must be > 0, got -0.1").
Model body_from_json(const nlohmann::json& body);
nlohmann::json body_to_json(const Model& model);
// The 17-link default person (de Leva 1996 masses, Drillis-Contini/Winter lengths), I-pose,
// Z up, facing -Y, left side at +X. See docs/dynamics.md.
Model default_body(double height_m = 1.75, double mass_kg = 70.0);

// Recomputes level, idx_q, idx_v, nq, nv and the topology from parents and joint types
// (body_from_json and default_body call it; call it after editing a Model by hand).
void finalize_model(Model& model);
// Mass, com and inertia of a solid truncated cone from joint to tip (radii r0 at the joint, r1
// at the tip). mass <= 0: from volume x density; otherwise the given mass.
void cylinder_inertia(const Eigen::Vector3d& tip, double r0, double r1, double mass_or_zero,
                      double* mass, Eigen::Vector3d* com, Eigen::Matrix3d* inertia);

}  // namespace kagami
