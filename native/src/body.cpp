// The body model: reading and validating the "body" JSON, solid-cylinder masses and inertias,
// and the default 17-link person from anthropometric tables (docs/dynamics.md).
#include "kagami/body.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "json_read.hpp"

namespace kagami {

int Model::find(const std::string& name) const {
  for (int i = 0; i < size(); ++i)
    if (links[i].name == name) return i;
  return -1;
}

int Model::max_level() const {
  int level = 0;
  for (const Link& link : links) level = std::max(level, link.level);
  return level;
}

namespace {

using nlohmann::json;

using json_read::describe;
using json_read::fmt;

// Message prefix naming a link: body: links[3] 'forearm_l'
std::string link_where(int index, const std::string& name) {
  std::string w = "body: links[" + std::to_string(index) + "]";
  if (!name.empty()) w += " '" + name + "'";
  return w;
}

[[noreturn]] void fail(const std::string& where, const std::string& field,
                       const std::string& what) {
  json_read::fail<BodyError>(where, field, what);
}

double read_number(const json& j, const std::string& where, const std::string& field) {
  return json_read::read_number<BodyError>(j, where, field);
}

Eigen::Vector3d read_vec3(const json& j, const std::string& where, const std::string& field) {
  return json_read::read_vec3<BodyError>(j, where, field);
}

// Sizes and masses past these are no body (and overflow its inertia: a radius of 1e110 m gives
// an infinite one).
constexpr double kMaxLinkMetres = 100.0, kMaxLinkKg = 1e6;

// A length (m) at most kMaxLinkMetres.
void check_size(double metres, const std::string& where, const std::string& field) {
  if (std::abs(metres) > kMaxLinkMetres)
    fail(where, field, "must be at most " + fmt(kMaxLinkMetres) + " m, got " + fmt(metres));
}

void check_size(const Eigen::Vector3d& v, const std::string& where, const std::string& field) {
  for (int i = 0; i < 3; ++i) check_size(v(i), where, field + "[" + std::to_string(i) + "]");
}

const json& require(const json& link, const char* field, const std::string& where) {
  auto it = link.find(field);
  if (it == link.end()) fail(where, field, "missing");
  return *it;
}

json vec_json(const Eigen::Vector3d& v) { return json::array({v(0), v(1), v(2)}); }

}  // namespace

void cylinder_inertia(const Eigen::Vector3d& tip, double r0, double r1, double mass_or_zero,
                      double* mass, Eigen::Vector3d* com, Eigen::Matrix3d* inertia) {
  const double length = tip.norm();
  const Eigen::Vector3d u = tip / length;
  // Slices of radius r(z) = r0 + (r1 - r0) z / L along the axis, per unit density:
  //   m = pi int r^2, first moment = pi int r^2 z, I_axis = pi/2 int r^4,
  //   I_perp(joint) = pi int (r^4 / 4 + r^2 z^2). The integrands have degree <= 4, so
  // 3-point Gauss-Legendre quadrature is exact.
  const double nodes[3] = {-std::sqrt(0.6), 0.0, std::sqrt(0.6)};
  const double weights[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  double m = 0, first = 0, axial = 0, perp = 0;
  for (int k = 0; k < 3; ++k) {
    const double z = 0.5 * length * (nodes[k] + 1.0);
    const double w = 0.5 * length * weights[k];
    const double r = r0 + (r1 - r0) * z / length;
    const double r2 = r * r;
    m += w * r2;
    first += w * r2 * z;
    axial += w * 0.5 * r2 * r2;
    perp += w * (0.25 * r2 * r2 + r2 * z * z);
  }
  const double zc = first / m;
  const double scale = mass_or_zero > 0 ? mass_or_zero / (M_PI * m) : kBodyDensity;
  const double total = scale * M_PI * m;
  const double i_axis = scale * M_PI * axial;
  const double i_perp = scale * M_PI * perp - total * zc * zc;  // parallel axis to the com
  *mass = total;
  *com = zc * u;
  *inertia =
      i_perp * (Eigen::Matrix3d::Identity() - u * u.transpose()) + i_axis * (u * u.transpose());
}

bool Model::in_subtree(int d, int l) const {
  return std::binary_search(subtrees[l].begin(), subtrees[l].end(), d);
}

void finalize_model(Model& model) {
  int nq = 0, nv = 0;
  for (int i = 0; i < model.size(); ++i) {
    Link& link = model.links[i];
    link.level = link.parent < 0 ? 0 : model.links[link.parent].level + 1;
    link.idx_q = nq;
    link.idx_v = nv;
    switch (link.joint) {
      case JointType::Free:
        nq += 7;
        nv += 6;
        break;
      case JointType::Ball:
        nq += 4;
        nv += 3;
        break;
      case JointType::Hinge:
        nq += 1;
        nv += 1;
        break;
      case JointType::Fixed:
        break;
    }
  }
  model.nq = nq;
  model.nv = nv;
  model.supports.assign(model.size(), {});
  model.subtrees.assign(model.size(), {});
  model.leaf.assign(model.size(), 1);
  for (int i = 0; i < model.size(); ++i) {
    const int parent = model.links[i].parent;
    if (parent >= 0) {
      model.supports[i] = model.supports[parent];
      model.leaf[parent] = 0;
    }
    model.supports[i].push_back(i);
    for (int a : model.supports[i]) model.subtrees[a].push_back(i);
  }
  if (!model.rest_root_given && !model.links.empty()) {
    // Lowest rest joint or tip on the ground.
    std::vector<Eigen::Vector3d> joint(model.size());
    double lowest = 0;
    for (int i = 0; i < model.size(); ++i) {
      const Link& link = model.links[i];
      joint[i] = link.parent < 0 ? Eigen::Vector3d::Zero()
                                 : Eigen::Vector3d(joint[link.parent] + link.offset);
      const double z = std::min(joint[i].z(), joint[i].z() + link.tip.z());
      lowest = i == 0 ? z : std::min(lowest, z);
    }
    model.rest_root_position = Eigen::Vector3d(0, 0, -lowest);
  }
}

namespace {

// Every link's name, checked before anything else, so a parent listed later is told apart from
// an unknown one.
std::vector<std::string> link_names(const json& links, std::map<std::string, int>& index_of) {
  std::vector<std::string> names(links.size());
  for (size_t i = 0; i < links.size(); ++i) {
    const json& l = links[i];
    const std::string where = link_where(static_cast<int>(i), "");
    if (!l.is_object()) throw BodyError(where + ": must be an object, got " + describe(l));
    const json& name = require(l, "name", where);
    if (!name.is_string() || name.get<std::string>().empty())
      fail(where, "name", "must be a non-empty string, got " + describe(name));
    names[i] = name.get<std::string>();
    auto [it, inserted] = index_of.emplace(names[i], static_cast<int>(i));
    if (!inserted)
      fail(link_where(static_cast<int>(i), names[i]), "name",
           "duplicate: links[" + std::to_string(it->second) + "] has the same name");
  }
  return names;
}

// Link idx's parent index (-1: the root, which `root` then holds).
int read_parent(const json& l, int idx, const std::vector<std::string>& names,
                const std::map<std::string, int>& index_of, const std::string& where, int& root) {
  const json& parent = require(l, "parent", where);
  if (parent.is_null()) {
    if (root >= 0)
      fail(where, "parent", "null, but '" + names[root] + "' is already the root (one root only)");
    root = idx;
    return -1;
  }
  if (!parent.is_string())
    fail(where, "parent", "must be a link name or null, got " + describe(parent));
  const std::string pname = parent.get<std::string>();
  auto it = index_of.find(pname);
  if (it == index_of.end()) fail(where, "parent", "unknown link '" + pname + "'");
  if (it->second == idx) fail(where, "parent", "is the link itself (a cycle)");
  if (it->second > idx)
    fail(where, "parent",
         "'" + pname +
             "' is listed after this link (parents must come before their "
             "children; a cycle is not a tree)");
  if (root < 0)
    fail(where, "parent", "'" + pname + "' comes before the root; the root must be listed first");
  return it->second;
}

// The link's offset, tip and radii.
void read_geometry(const json& l, const std::string& where, Link& link) {
  if (link.parent < 0) {
    if (auto o = l.find("offset"); o != l.end())
      read_vec3(*o, where, "offset");  // ignored, but sane
    link.offset.setZero();
  } else {
    link.offset = read_vec3(require(l, "offset", where), where, "offset");
    check_size(link.offset, where, "offset");
  }
  link.tip = read_vec3(require(l, "tip", where), where, "tip");
  check_size(link.tip, where, "tip");
  if (link.tip.norm() < 1e-9)
    fail(where, "tip", "has zero length (the cylinder needs a direction)");

  const bool has_radius = l.contains("radius"), has_radii = l.contains("radii");
  if (has_radius && has_radii) fail(where, "radius", "give either radius or radii, not both");
  if (has_radius) {
    const double r = read_number(l["radius"], where, "radius");
    if (!(r > 0)) fail(where, "radius", "must be > 0, got " + fmt(r));
    check_size(r, where, "radius");
    link.radius_joint = link.radius_tip = r;
  } else if (has_radii) {
    const json& radii = l["radii"];
    if (!radii.is_array() || radii.size() != 2)
      fail(where, "radii", "must be [radius at joint, radius at tip], got " + describe(radii));
    link.radius_joint = read_number(radii[0], where, "radii[0]");
    link.radius_tip = read_number(radii[1], where, "radii[1]");
    if (!(link.radius_joint > 0))
      fail(where, "radii[0]", "must be > 0, got " + fmt(link.radius_joint));
    if (!(link.radius_tip > 0)) fail(where, "radii[1]", "must be > 0, got " + fmt(link.radius_tip));
    check_size(link.radius_joint, where, "radii[0]");
    check_size(link.radius_tip, where, "radii[1]");
  } else {
    fail(where, "radius", "missing (give radius or radii)");
  }
}

// The link's joint type and (hinge) axis.
void read_joint(const json& l, const std::string& where, Link& link) {
  std::string dof = link.parent < 0 ? "free" : "ball";
  if (auto d = l.find("dof"); d != l.end()) {
    if (!d->is_string())
      fail(where, "dof", "must be \"ball\", \"hinge\" or \"fixed\", got " + describe(*d));
    dof = d->get<std::string>();
    // "ball" is the contract's default, so a file that spells it out on the root means what
    // one that leaves it out means: the root's rotation and position are both free.
    if (link.parent < 0 && dof != "free" && dof != "ball")
      fail(where, "dof", "\"" + dof + "\": the root is always a free joint (floating base)");
  }
  if (link.parent < 0) {
    link.joint = JointType::Free;
  } else if (dof == "ball") {
    link.joint = JointType::Ball;
  } else if (dof == "hinge") {
    link.joint = JointType::Hinge;
  } else if (dof == "fixed") {
    link.joint = JointType::Fixed;
  } else {
    fail(where, "dof", "unknown \"" + dof + "\" (use \"ball\", \"hinge\" or \"fixed\")");
  }
  if (link.joint == JointType::Hinge) {
    const Eigen::Vector3d axis = read_vec3(require(l, "axis", where), where, "axis");
    if (axis.norm() < 1e-9) fail(where, "axis", "has zero length");
    link.axis = axis.normalized();
  } else if (l.contains("axis")) {
    fail(where, "axis", "only a hinge has an axis (dof is \"" + dof + "\")");
  }
}

}  // namespace

Model body_from_json(const json& body) {
  if (!body.is_object())
    throw BodyError("body: must be an object {\"links\": [...]}, got " + describe(body));
  auto links_it = body.find("links");
  if (links_it == body.end()) throw BodyError("body: links: missing");
  const json& links = *links_it;
  if (!links.is_array() || links.empty())
    throw BodyError("body: links: must be a non-empty array of links");

  Model model;
  if (auto g = body.find("rest_root_position"); g != body.end()) {
    model.rest_root_position = read_vec3(*g, "body", "rest_root_position");
    model.rest_root_given = true;
  }
  std::map<std::string, int> index_of;
  const std::vector<std::string> names = link_names(links, index_of);
  int roots = 0;
  for (const json& l : links)
    if (l.contains("parent") && l["parent"].is_null()) ++roots;
  if (roots == 0) throw BodyError("body: links: no root (exactly one link needs \"parent\": null)");

  int root = -1;
  for (size_t i = 0; i < links.size(); ++i) {
    const json& l = links[i];
    const int idx = static_cast<int>(i);
    const std::string where = link_where(idx, names[i]);
    Link link;
    link.name = names[i];
    link.parent = read_parent(l, idx, names, index_of, where, root);
    read_geometry(l, where, link);
    double given_mass = 0;
    if (auto m = l.find("mass"); m != l.end()) {
      given_mass = read_number(*m, where, "mass");
      if (!(given_mass > 0)) fail(where, "mass", "must be > 0 kg, got " + fmt(given_mass));
      if (given_mass > kMaxLinkKg)
        fail(where, "mass", "must be at most " + fmt(kMaxLinkKg) + " kg, got " + fmt(given_mass));
      link.mass_given = true;
    }
    read_joint(l, where, link);
    cylinder_inertia(link.tip, link.radius_joint, link.radius_tip, given_mass, &link.mass,
                     &link.com, &link.inertia);
    model.links.push_back(link);
  }
  finalize_model(model);
  return model;
}

json body_to_json(const Model& model) {
  json links = json::array();
  for (const Link& link : model.links) {
    json l;
    l["name"] = link.name;
    l["parent"] = link.parent < 0 ? json(nullptr) : json(model.links[link.parent].name);
    l["offset"] = vec_json(link.offset);
    l["tip"] = vec_json(link.tip);
    if (link.radius_joint == link.radius_tip)
      l["radius"] = link.radius_joint;
    else
      l["radii"] = json::array({link.radius_joint, link.radius_tip});
    l["mass"] = link.mass;
    switch (link.joint) {
      case JointType::Free:
        break;
      case JointType::Ball:
        l["dof"] = "ball";
        break;
      case JointType::Hinge:
        l["dof"] = "hinge";
        l["axis"] = vec_json(link.axis);
        break;
      case JointType::Fixed:
        l["dof"] = "fixed";
        break;
    }
    links.push_back(l);
  }
  json body = {{"links", links}};
  if (model.rest_root_given) body["rest_root_position"] = vec_json(model.rest_root_position);
  return body;
}

Model default_body(double height_m, double mass_kg) {
  if (!(height_m > 0) || !std::isfinite(height_m))
    throw BodyError("default_body: height must be > 0 m, got " + fmt(height_m));
  if (!(mass_kg > 0) || !std::isfinite(mass_kg))
    throw BodyError("default_body: mass must be > 0 kg, got " + fmt(mass_kg));
  const double H = height_m;
  // Heights above the floor as fractions of stature (Drillis & Contini 1966, as drawn in Winter,
  // Biomechanics and Motor Control of Human Movement, fig. 4.1): hip (greater trochanter) 0.530,
  // knee 0.285, ankle 0.039, shoulder 0.818, chin 0.870; widths: shoulders (biacromial) 0.259,
  // foot length 0.152. Lumbar and thoracic divisions of the trunk: 0.600 and 0.720 (chosen so
  // that the three trunk links are about as long as de Leva's lower, middle and upper trunk).
  const double z_hip = 0.530, z_knee = 0.285, z_ankle = 0.039, z_shoulder = 0.818, z_chin = 0.870;
  const double z_lumbar = 0.600, z_thorax = 0.720;
  const double shoulder_half = 0.259 / 2, hip_half = 0.050;  // hip joint centres ~0.1 H apart
  const double upper_arm = 0.186, forearm = 0.146, hand = 0.108, foot_length = 0.152;
  // Segment masses, fractions of body mass: de Leva (1996), table 4, males. The head segment
  // (6.94 %, head and neck) is split 5.94 % head / 1.00 % neck.
  struct Segment {
    const char* name;
    const char* parent;
    Eigen::Vector3d offset, tip;  // fractions of H
    double mass_fraction;
  };
  const double hx = hip_half, sx = shoulder_half;
  const std::vector<Segment> segments = {
      {"pelvis", nullptr, {0, 0, 0}, {0, 0, z_lumbar - z_hip}, 0.1117},
      {"spine", "pelvis", {0, 0, z_lumbar - z_hip}, {0, 0, z_thorax - z_lumbar}, 0.1633},
      {"chest", "spine", {0, 0, z_thorax - z_lumbar}, {0, 0, z_shoulder - z_thorax}, 0.1596},
      {"neck", "chest", {0, 0, z_shoulder - z_thorax}, {0, 0, z_chin - z_shoulder}, 0.0100},
      {"head", "neck", {0, 0, z_chin - z_shoulder}, {0, 0, 1.0 - z_chin}, 0.0594},
      {"upperarm_l", "chest", {sx, 0, z_shoulder - z_thorax}, {0, 0, -upper_arm}, 0.0271},
      {"forearm_l", "upperarm_l", {0, 0, -upper_arm}, {0, 0, -forearm}, 0.0162},
      {"hand_l", "forearm_l", {0, 0, -forearm}, {0, 0, -hand}, 0.0061},
      {"upperarm_r", "chest", {-sx, 0, z_shoulder - z_thorax}, {0, 0, -upper_arm}, 0.0271},
      {"forearm_r", "upperarm_r", {0, 0, -upper_arm}, {0, 0, -forearm}, 0.0162},
      {"hand_r", "forearm_r", {0, 0, -forearm}, {0, 0, -hand}, 0.0061},
      {"thigh_l", "pelvis", {hx, 0, 0}, {0, 0, z_knee - z_hip}, 0.1416},
      {"shin_l", "thigh_l", {0, 0, z_knee - z_hip}, {0, 0, z_ankle - z_knee}, 0.0433},
      {"foot_l",
       "shin_l",
       {0, 0, z_ankle - z_knee},
       {0, -0.75 * foot_length, -z_ankle * 0.6},
       0.0137},
      {"thigh_r", "pelvis", {-hx, 0, 0}, {0, 0, z_knee - z_hip}, 0.1416},
      {"shin_r", "thigh_r", {0, 0, z_knee - z_hip}, {0, 0, z_ankle - z_knee}, 0.0433},
      {"foot_r",
       "shin_r",
       {0, 0, z_ankle - z_knee},
       {0, -0.75 * foot_length, -z_ankle * 0.6},
       0.0137},
  };
  json links = json::array();
  for (const Segment& s : segments) {
    const double mass = s.mass_fraction * mass_kg;
    const double length = s.tip.norm() * H;
    // Radius of the solid cylinder of this length and mass at 1000 kg/m^3: geometry and mass
    // agree, and the radii come out as a person's (thigh ~0.086 m at 1.75 m, 70 kg).
    const double radius = std::sqrt(mass / (kBodyDensity * M_PI * length));
    json l = {{"name", s.name},
              {"parent", s.parent ? json(s.parent) : json(nullptr)},
              {"offset", vec_json(s.offset * H)},
              {"tip", vec_json(s.tip * H)},
              {"radius", radius},
              {"mass", mass}};
    links.push_back(l);
  }
  json body = {{"links", links},
               {"rest_root_position", vec_json(Eigen::Vector3d(0, 0, z_hip * H))}};
  return body_from_json(body);
}

}  // namespace kagami
