// The body model: every validation error names its link and field; masses, centres of mass and
// inertias of cylinders and frusta; the default 17-link person; JSON round trip; poses.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "kagami/body.hpp"
#include "kagami/pose.hpp"

using namespace kagami;
using nlohmann::json;

namespace {

json small_body() {
  return json::parse(R"({"links": [
    {"name": "pelvis", "parent": null, "offset": [0, 0, 0], "tip": [0, 0, 0.12], "radius": 0.14},
    {"name": "thigh_l", "parent": "pelvis", "offset": [0.1, 0, 0], "tip": [0, 0, -0.4], "radius": 0.08},
    {"name": "shin_l", "parent": "thigh_l", "offset": [0, 0, -0.4], "tip": [0, 0, -0.4], "radius": 0.05}
  ]})");
}

// The BodyError message of body_from_json(body), or "" when it is accepted.
std::string error_of(const json& body) {
  try {
    body_from_json(body);
  } catch (const BodyError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_BODY_ERROR(body, ...)                                                              \
  do {                                                                                            \
    const std::string message = error_of(body);                                                   \
    EXPECT_FALSE(message.empty()) << "accepted";                                                  \
    for (const char* part : {__VA_ARGS__})                                                        \
      EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message; \
  } while (0)

}  // namespace

TEST(Body, SmallBodyIsAccepted) {
  const Model m = body_from_json(small_body());
  ASSERT_EQ(m.size(), 3);
  EXPECT_EQ(m.find("shin_l"), 2);
  EXPECT_EQ(m.find("nope"), -1);
  EXPECT_EQ(m.links[2].parent, 1);
  EXPECT_EQ(m.links[2].level, 2);
  EXPECT_EQ(m.max_level(), 2);
  EXPECT_EQ(m.nq, 7 + 4 + 4);
  EXPECT_EQ(m.nv, 6 + 3 + 3);
  EXPECT_EQ(m.links[0].joint, JointType::Free);
  EXPECT_EQ(m.links[1].joint, JointType::Ball);
  EXPECT_EQ(m.links[2].idx_q, 11);
  EXPECT_EQ(m.links[2].idx_v, 9);
  // The lowest rest point (shin tip at z = -0.8) is put on the ground.
  EXPECT_NEAR(m.rest_root_position.z(), 0.8, 1e-12);
}

TEST(Body, UnknownParent) {
  json b = small_body();
  b["links"][2]["parent"] = "thigh_x";
  EXPECT_BODY_ERROR(b, "links[2]", "'shin_l'", "parent", "unknown link 'thigh_x'");
}

TEST(Body, ParentAfterChild) {
  json b = small_body();
  std::swap(b["links"][1], b["links"][2]);
  EXPECT_BODY_ERROR(b, "links[1]", "'shin_l'", "parent", "'thigh_l' is listed after");
}

TEST(Body, CycleIsRejected) {
  json b = small_body();
  b["links"][1]["parent"] = "shin_l";  // thigh <- shin <- thigh
  EXPECT_BODY_ERROR(b, "'thigh_l'", "parent", "cycle");
  b["links"][1]["parent"] = "thigh_l";  // its own parent
  EXPECT_BODY_ERROR(b, "'thigh_l'", "parent", "the link itself");
}

TEST(Body, TwoRootsOrNoRoot) {
  json b = small_body();
  b["links"][2]["parent"] = nullptr;
  EXPECT_BODY_ERROR(b, "links[2]", "'shin_l'", "parent", "'pelvis' is already the root");
  json c = small_body();
  c["links"][0]["parent"] = "shin_l";
  EXPECT_BODY_ERROR(c, "no root");
}

TEST(Body, DuplicateNames) {
  json b = small_body();
  b["links"][2]["name"] = "thigh_l";
  EXPECT_BODY_ERROR(b, "links[2]", "'thigh_l'", "name", "duplicate", "links[1]");
}

TEST(Body, NonFiniteNumbers) {
  json b = small_body();
  b["links"][1]["offset"][1] = std::nan("");
  EXPECT_BODY_ERROR(b, "'thigh_l'", "offset[1]", "finite");
  json c = small_body();
  c["links"][2]["tip"][2] = INFINITY;
  EXPECT_BODY_ERROR(c, "'shin_l'", "tip[2]", "finite");
  json d = small_body();
  d["links"][2]["radius"] = std::nan("");
  EXPECT_BODY_ERROR(d, "'shin_l'", "radius", "finite");
  json e = small_body();
  e["links"][2]["mass"] = INFINITY;
  EXPECT_BODY_ERROR(e, "'shin_l'", "mass", "finite");
}

TEST(Body, BadRadius) {
  json b = small_body();
  b["links"][1]["radius"] = -0.1;
  EXPECT_BODY_ERROR(b, "'thigh_l'", "radius", "> 0", "-0.1");
  b["links"][1]["radius"] = 0;
  EXPECT_BODY_ERROR(b, "'thigh_l'", "radius", "> 0");
  json c = small_body();
  c["links"][1].erase("radius");
  c["links"][1]["radii"] = {0.08, 0.0};
  EXPECT_BODY_ERROR(c, "'thigh_l'", "radii[1]", "> 0");
  c["links"][1]["radii"] = {0.08};
  EXPECT_BODY_ERROR(c, "'thigh_l'", "radii", "[radius at joint, radius at tip]");
  c["links"][1]["radius"] = 0.08;
  c["links"][1]["radii"] = {0.08, 0.07};
  EXPECT_BODY_ERROR(c, "'thigh_l'", "radius", "not both");
}

TEST(Body, ZeroLengthTip) {
  json b = small_body();
  b["links"][2]["tip"] = {0, 0, 0};
  EXPECT_BODY_ERROR(b, "'shin_l'", "tip", "zero length");
}

TEST(Body, HingeAxis) {
  json b = small_body();
  b["links"][2]["dof"] = "hinge";
  EXPECT_BODY_ERROR(b, "'shin_l'", "axis", "missing");
  b["links"][2]["axis"] = {0, 0, 0};
  EXPECT_BODY_ERROR(b, "'shin_l'", "axis", "zero length");
  b["links"][2]["axis"] = {std::nan(""), 1, 0};
  EXPECT_BODY_ERROR(b, "'shin_l'", "axis[0]", "finite");
  b["links"][2]["axis"] = {2, 0, 0};
  const Model m = body_from_json(b);
  EXPECT_EQ(m.links[2].joint, JointType::Hinge);
  EXPECT_NEAR((m.links[2].axis - Eigen::Vector3d::UnitX()).norm(), 0, 1e-15);
  EXPECT_EQ(m.nq, 7 + 4 + 1);
  EXPECT_EQ(m.nv, 6 + 3 + 1);
  json c = small_body();
  c["links"][1]["axis"] = {1, 0, 0};
  EXPECT_BODY_ERROR(c, "'thigh_l'", "axis", "only a hinge");
}

TEST(Body, UnknownDof) {
  json b = small_body();
  b["links"][2]["dof"] = "slider";
  EXPECT_BODY_ERROR(b, "'shin_l'", "dof", "unknown \"slider\"");
  json c = small_body();
  c["links"][0]["dof"] = "hinge";
  EXPECT_BODY_ERROR(c, "'pelvis'", "dof", "root is always a free joint");
  // "ball" is the default dof, so spelling it out on the root changes nothing.
  json r = small_body();
  r["links"][0]["dof"] = "ball";
  EXPECT_EQ(body_from_json(r).links[0].joint, JointType::Free);
  EXPECT_EQ(body_from_json(r).nv, 6 + 3 + 3);
  json d = small_body();
  d["links"][2]["dof"] = "fixed";
  EXPECT_EQ(body_from_json(d).nv, 6 + 3);
}

TEST(Body, MissingFields) {
  for (const char* field : {"name", "parent", "offset", "tip", "radius"}) {
    json b = small_body();
    b["links"][1].erase(field);
    EXPECT_BODY_ERROR(b, "links[1]", field, "missing");
  }
  EXPECT_BODY_ERROR(json::object(), "links", "missing");
  EXPECT_BODY_ERROR(json::parse(R"({"links": []})"), "links", "non-empty");
  json b = small_body();
  b["links"][1]["tip"] = {0, 1};
  EXPECT_BODY_ERROR(b, "'thigh_l'", "tip", "3 numbers");
  b["links"][1]["tip"] = "up";
  EXPECT_BODY_ERROR(b, "'thigh_l'", "tip", "3 numbers");
  json c = small_body();
  c["links"][1]["mass"] = 0;
  EXPECT_BODY_ERROR(c, "'thigh_l'", "mass", "> 0");
  // The root's offset is ignored and may be absent.
  json d = small_body();
  d["links"][0].erase("offset");
  EXPECT_EQ(error_of(d), "");
}

TEST(Body, CylinderMassComInertia) {
  json b = small_body();
  const Model m = body_from_json(b);
  const Link& thigh = m.links[1];
  const double r = 0.08, L = 0.4, mass = 1000 * M_PI * r * r * L;
  EXPECT_NEAR(thigh.mass, mass, 1e-12);
  EXPECT_NEAR((thigh.com - Eigen::Vector3d(0, 0, -0.2)).norm(), 0, 1e-15);
  const double perp = mass * (3 * r * r + L * L) / 12, axial = mass * r * r / 2;
  EXPECT_NEAR(thigh.inertia(0, 0), perp, 1e-14);
  EXPECT_NEAR(thigh.inertia(1, 1), perp, 1e-14);
  EXPECT_NEAR(thigh.inertia(2, 2), axial, 1e-14);
  EXPECT_NEAR(thigh.inertia(0, 1), 0, 1e-15);
  // A given mass scales the density; the com stays.
  b["links"][1]["mass"] = 9.0;
  const Model g = body_from_json(b);
  EXPECT_DOUBLE_EQ(g.links[1].mass, 9.0);
  EXPECT_NEAR(g.links[1].inertia(2, 2), 9.0 * r * r / 2, 1e-14);
  EXPECT_TRUE(g.links[1].mass_given);
}

TEST(Body, TiltedCylinderInertiaIsRotated) {
  json b = small_body();
  b["links"][1]["tip"] = {0.3, 0, -0.4};  // length 0.5, axis u = (0.6, 0, -0.8)
  const Model m = body_from_json(b);
  const Link& l = m.links[1];
  const Eigen::Vector3d u(0.6, 0, -0.8);
  const double r = 0.08, L = 0.5, mass = 1000 * M_PI * r * r * L;
  EXPECT_NEAR(u.dot(l.inertia * u), mass * r * r / 2, 1e-13);
  EXPECT_NEAR(Eigen::Vector3d::UnitY().dot(l.inertia * Eigen::Vector3d::UnitY()),
              mass * (3 * r * r + L * L) / 12, 1e-13);
  EXPECT_NEAR((l.com - 0.25 * u).norm(), 0, 1e-15);
}

TEST(Body, FrustumMatchesClosedForm) {
  json b = small_body();
  b["links"][1].erase("radius");
  const double r0 = 0.09, r1 = 0.05, L = 0.4;
  b["links"][1]["radii"] = {r0, r1};
  const Model m = body_from_json(b);
  const Link& l = m.links[1];
  const double V = M_PI * L / 3 * (r0 * r0 + r0 * r1 + r1 * r1);
  EXPECT_NEAR(l.mass, 1000 * V, 1e-12);
  const double zc = L * (r0 * r0 + 2 * r0 * r1 + 3 * r1 * r1) / (4 * (r0 * r0 + r0 * r1 + r1 * r1));
  EXPECT_NEAR(l.com.z(), -zc, 1e-15);
  // Axial moment of a frustum: (3 m / 10) (r0^5 - r1^5) / (r0^3 - r1^3).
  const double axial =
      0.3 * l.mass * (std::pow(r0, 5) - std::pow(r1, 5)) / (std::pow(r0, 3) - std::pow(r1, 3));
  EXPECT_NEAR(l.inertia(2, 2), axial, 1e-14);
  EXPECT_EQ(l.radius_joint, r0);
  EXPECT_EQ(l.radius_tip, r1);
}

TEST(Body, DefaultBodyHas17PlausibleLinks) {
  const Model m = default_body(1.75, 70.0);
  ASSERT_EQ(m.size(), 17);
  const char* names[] = {"pelvis",    "spine",  "chest",      "neck",      "head",   "upperarm_l",
                         "forearm_l", "hand_l", "upperarm_r", "forearm_r", "hand_r", "thigh_l",
                         "shin_l",    "foot_l", "thigh_r",    "shin_r",    "foot_r"};
  for (const char* n : names) EXPECT_GE(m.find(n), 0) << n;
  const std::pair<const char*, const char*> tree[] = {
      {"spine", "pelvis"},     {"chest", "spine"},      {"neck", "chest"},
      {"head", "neck"},        {"upperarm_l", "chest"}, {"forearm_l", "upperarm_l"},
      {"hand_l", "forearm_l"}, {"upperarm_r", "chest"}, {"thigh_l", "pelvis"},
      {"shin_l", "thigh_l"},   {"foot_l", "shin_l"},    {"thigh_r", "pelvis"},
      {"shin_r", "thigh_r"},   {"foot_r", "shin_r"}};
  for (auto [child, par] : tree)
    EXPECT_EQ(m.links[m.links[m.find(child)].parent].name, par) << child;
  double total = 0;
  for (const Link& l : m.links) {
    total += l.mass;
    EXPECT_EQ(l.joint, l.parent < 0 ? JointType::Free : JointType::Ball) << l.name;
    EXPECT_GT(l.radius_joint, 0.02) << l.name;
    EXPECT_LT(l.radius_joint, 0.16) << l.name;
  }
  EXPECT_NEAR(total, 70.0, 1e-9);
  EXPECT_EQ(m.nq, 7 + 16 * 4);
  EXPECT_EQ(m.nv, 6 + 16 * 3);
  const Link& thigh = m.links[m.find("thigh_l")];
  EXPECT_NEAR(thigh.radius_joint, 0.08, 0.01);
  EXPECT_NEAR(thigh.mass, 0.1416 * 70, 1e-9);       // de Leva 1996
  EXPECT_GT(thigh.offset.x(), 0);                   // left side at +X
  EXPECT_LT(m.links[m.find("foot_l")].tip.y(), 0);  // toes point to the front, -Y
  EXPECT_LT(m.links[m.find("hand_r")].tip.z(), 0);  // arms hang down (I-pose)
  // Standing: head top at the stature, the ankle at 0.039 H.
  Eigen::Vector3d head = m.rest_root_position, ankle = m.rest_root_position;
  for (const char* n : {"spine", "chest", "neck", "head"}) head += m.links[m.find(n)].offset;
  head += m.links[m.find("head")].tip;
  for (const char* n : {"thigh_l", "shin_l", "foot_l"}) ankle += m.links[m.find(n)].offset;
  EXPECT_NEAR(head.z(), 1.75, 1e-12);
  EXPECT_NEAR(ankle.z(), 0.039 * 1.75, 1e-12);
  EXPECT_THROW(default_body(-1, 70), BodyError);
  EXPECT_THROW(default_body(1.7, 0), BodyError);
}

TEST(Body, JsonRoundTrip) {
  json b = small_body();
  b["links"][2]["dof"] = "hinge";
  b["links"][2]["axis"] = {1, 0, 0};
  b["links"][1].erase("radius");
  b["links"][1]["radii"] = {0.09, 0.06};
  const Model m = body_from_json(b);
  const Model r = body_from_json(body_to_json(m));
  ASSERT_EQ(r.size(), m.size());
  for (int i = 0; i < m.size(); ++i) {
    EXPECT_EQ(r.links[i].name, m.links[i].name);
    EXPECT_EQ(r.links[i].parent, m.links[i].parent);
    EXPECT_EQ(r.links[i].joint, m.links[i].joint);
    EXPECT_DOUBLE_EQ(r.links[i].mass, m.links[i].mass);
    EXPECT_NEAR((r.links[i].inertia - m.links[i].inertia).norm(), 0, 1e-15);
    EXPECT_EQ(r.links[i].radius_tip, m.links[i].radius_tip);
  }
  const Model d = default_body(1.8, 80);
  EXPECT_NEAR((body_from_json(body_to_json(d)).rest_root_position - d.rest_root_position).norm(), 0,
              1e-15);
}

// ---- poses ----

namespace {
std::string pose_error_of(const Model& m, const json& pose) {
  try {
    pose_from_json(m, pose, "shot.json: keyframes[1]");
  } catch (const PoseError& e) {
    return e.what();
  }
  return "";
}
json small_pose() {
  return json::parse(R"({"root_position": [0.1, 0.2, 0.9], "root_rotation": [1, 0, 0, 0],
                         "rotations": {"thigh_l": [0.9238795325112867, 0.3826834323650898, 0, 0]}})");
}
}  // namespace

TEST(Pose, ReadsContractPose) {
  const Model m = body_from_json(small_body());
  const Pose p = pose_from_json(m, small_pose(), "x");
  EXPECT_EQ(p.rotations.size(), 3u);
  EXPECT_NEAR(p.rotations[1].x(), 0.3826834323650898, 1e-15);
  EXPECT_TRUE(p.rotations[2].isApprox(Eigen::Quaterniond::Identity()));  // not listed: identity
  EXPECT_NEAR((p.root_position - Eigen::Vector3d(0.1, 0.2, 0.9)).norm(), 0, 1e-15);
  const Pose back = pose_from_json(m, pose_to_json(m, p), "x");
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(back.rotations[i].isApprox(p.rotations[i], 1e-15));
}

TEST(Pose, ErrorsNameTheField) {
  const Model m = body_from_json(small_body());
  json p = small_pose();
  p["rotations"]["tail"] = {1, 0, 0, 0};
  EXPECT_NE(
      pose_error_of(m, p).find("shot.json: keyframes[1]: rotations.tail: unknown link 'tail'"),
      std::string::npos)
      << pose_error_of(m, p);
  p = small_pose();
  p["rotations"]["thigh_l"] = {1, 0.1, 0, 0};
  EXPECT_NE(pose_error_of(m, p).find("rotations.thigh_l: quaternion norm 1.00499"),
            std::string::npos)
      << pose_error_of(m, p);
  p["rotations"]["thigh_l"] = {1, 0.0001, 0, 0};  // within 1e-3: normalised
  EXPECT_EQ(pose_error_of(m, p), "");
  p["rotations"]["thigh_l"] = {1, std::nan(""), 0, 0};
  EXPECT_NE(pose_error_of(m, p).find("rotations.thigh_l[1]: must be finite"), std::string::npos)
      << pose_error_of(m, p);
  p = small_pose();
  p["root_rotation"] = {0.5, 0, 0, 0};
  EXPECT_NE(pose_error_of(m, p).find("root_rotation: quaternion norm 0.5"), std::string::npos);
  p = small_pose();
  p["root_position"][2] = INFINITY;
  EXPECT_NE(pose_error_of(m, p).find("root_position[2]: must be finite"), std::string::npos);
  p = small_pose();
  p.erase("root_position");
  EXPECT_NE(pose_error_of(m, p).find("root_position: missing"), std::string::npos);
  p = small_pose();
  p["rotations"]["pelvis"] = {1, 0, 0, 0};
  EXPECT_NE(pose_error_of(m, p).find("rotations.pelvis: 'pelvis' is the root"), std::string::npos);
}

TEST(Pose, HingeRotationIsProjectedOntoTheAxis) {
  json b = small_body();
  b["links"][2]["dof"] = "hinge";
  b["links"][2]["axis"] = {1, 0, 0};
  const Model m = body_from_json(b);
  json p = small_pose();
  // 0.6 rad about x composed with a twist about z: only the x part survives.
  const Eigen::Quaterniond r = Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()));
  p["rotations"]["shin_l"] = {r.w(), r.x(), 0.0, 0.0};
  const Pose pose = pose_from_json(m, p, "x");
  EXPECT_NEAR(hinge_angle(pose.rotations[2], m.links[2].axis), 0.6, 1e-12);
  const Eigen::Quaterniond off =
      r * Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  p["rotations"]["shin_l"] = {off.w(), off.x(), off.y(), off.z()};
  const Pose projected = pose_from_json(m, p, "x");
  EXPECT_NEAR(projected.rotations[2].y(), 0, 1e-15);
  EXPECT_NEAR(projected.rotations[2].z(), 0, 1e-15);
  EXPECT_NEAR(projected.rotations[2].norm(), 1, 1e-15);
  Eigen::VectorXd q;
  pose_to_q(m, projected, q);
  ASSERT_EQ(q.size(), m.nq);
  const Pose back = q_to_pose(m, q);
  EXPECT_TRUE(back.rotations[2].isApprox(projected.rotations[2], 1e-14));
}

TEST(Pose, QRoundTripAndLayout) {
  const Model m = default_body(1.75, 70);
  Pose p = identity_pose(m);
  EXPECT_NEAR((p.root_position - m.rest_root_position).norm(), 0, 0);
  p.root_position = Eigen::Vector3d(1, 2, 3);
  p.rotations[0] =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()));
  p.rotations[5] = Eigen::Quaterniond(Eigen::AngleAxisd(-1.1, Eigen::Vector3d(0, 1, 0)));
  Eigen::VectorXd q;
  pose_to_q(m, p, q);
  ASSERT_EQ(q.size(), m.nq);
  EXPECT_EQ(q(0), 1);
  EXPECT_EQ(q(2), 3);
  EXPECT_NEAR(q(3), p.rotations[0].w(), 1e-15);  // root [px py pz qw qx qy qz]
  EXPECT_NEAR(q(m.links[5].idx_q + 2), p.rotations[5].y(), 1e-15);
  const Pose back = q_to_pose(m, q);
  for (int i = 0; i < m.size(); ++i) EXPECT_TRUE(back.rotations[i].isApprox(p.rotations[i], 1e-15));
  EXPECT_THROW(q_to_pose(m, Eigen::VectorXd(3)), std::invalid_argument);
}
