// Test data for the solver tests: textured cylinders rendered with OpenCV from a known motion of
// a body (a walk-like swing), written as a shot (image sequence) with its true motion.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/motion.hpp"
#include "kagami/pose.hpp"

namespace kagami::testing {

inline Eigen::Quaterniond axis_rotation(const Eigen::Vector3d& axis, double angle) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

// A walk-like motion of the default body (facing -Y): legs and arms swing about X, knees and
// elbows bend, the pelvis drifts sideways, bobs and turns.
inline Pose synthetic_pose(const Model& model, int frame, double period = 40.0) {
  const double w = 2 * M_PI * frame / period;
  Pose pose = identity_pose(model);
  pose.root_position = Eigen::Vector3d(0.25 * std::sin(w * 0.25), 0.1 * std::sin(w * 0.15),
                                       0.93 + 0.02 * std::cos(2 * w));
  pose.rotations[0] = axis_rotation(Eigen::Vector3d::UnitZ(), 0.35 * std::sin(w * 0.2));
  auto set = [&](const char* name, const Eigen::Quaterniond& q) {
    const int l = model.find(name);
    if (l >= 0) pose.rotations[l] = q;
  };
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(),
                        Z = Eigen::Vector3d::UnitZ();
  set("thigh_l", axis_rotation(X, 0.45 * std::sin(w)));
  set("thigh_r", axis_rotation(X, -0.45 * std::sin(w)));
  set("shin_l", axis_rotation(X, -0.35 * (1 - std::cos(w + 0.8))));
  set("shin_r", axis_rotation(X, -0.35 * (1 + std::cos(w + 0.8))));
  set("upperarm_l", axis_rotation(X, -0.4 * std::sin(w)) * axis_rotation(Y, 0.15));
  set("upperarm_r", axis_rotation(X, 0.4 * std::sin(w)) * axis_rotation(Y, -0.15));
  set("forearm_l", axis_rotation(X, 0.3 + 0.25 * std::sin(w + 0.5)));
  set("forearm_r", axis_rotation(X, 0.3 - 0.25 * std::sin(w + 0.5)));
  set("spine", axis_rotation(Z, 0.15 * std::sin(w)) * axis_rotation(X, 0.05 * std::sin(2 * w)));
  set("chest", axis_rotation(Z, 0.12 * std::sin(w + 0.3)));
  set("head", axis_rotation(Z, 0.2 * std::sin(w * 0.5)));
  return pose;
}

// A camera 5 m away at hip height looking at the origin; azimuth 0 sees the body's front (from
// -Y), 90 degrees its left side (from +X).
inline Camera synthetic_camera(int width, int height, double azimuth_deg = 50) {
  Camera c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = 1.25 * width;
  c.cx = (width - 1) / 2.0;
  c.cy = (height - 1) / 2.0;
  const double a = azimuth_deg * M_PI / 180;
  const Eigen::Vector3d x(std::cos(a), std::sin(a), 0), y(0, 0, -1),
      z(-std::sin(a), std::cos(a), 0);
  const Eigen::Vector3d centre(5 * std::sin(a), -5 * std::cos(a), 0.95);
  c.world_to_camera.setIdentity();
  c.world_to_camera.row(0).head<3>() = x;
  c.world_to_camera.row(1).head<3>() = y;
  c.world_to_camera.row(2).head<3>() = z;
  c.world_to_camera.topRightCorner<3, 1>() = -(c.world_to_camera.topLeftCorner<3, 3>() * centre);
  return c;
}

// Albedo of a link's surface at axial fraction s and angle phi (a smooth, non-repeating pattern).
inline double synthetic_texture(int link, double s, double phi, double length) {
  const double a = s * length * 40;  // about 40 units per metre along the link
  return 0.5 + 0.18 * std::sin(3 * phi + 1.7 * link) + 0.14 * std::sin(a + 2 * phi + link) +
         0.1 * std::sin(0.37 * a * (1 + 0.1 * link) - 5 * phi);
}

// Renders the posed cylinders (ray against each link's axis, as the solver's model) on a
// textured static background; an optional occluder is a vertical textured bar in front of
// everything, centred on column occluder_u (pixels, < 0: none). Links named in `plain` are one
// light grey, like bare skin or a plain sleeve, which gives optical flow little to hold.
inline cv::Mat render_synthetic(const Model& model, const Camera& camera, const Pose& pose,
                                double occluder_u = -1, const std::set<std::string>& plain = {}) {
  Kinematics kin;
  forward_kinematics(model, pose, kin);
  cv::Mat image(camera.height, camera.width, CV_8U);
  std::vector<float> depth(static_cast<size_t>(camera.width) * camera.height, 1e30f);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const double g = 0.35 + 0.12 * std::sin(x * 0.11) * std::sin(y * 0.07) +
                       0.08 * std::sin((x + 2 * y) * 0.031);
      image.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(255 * g);
    }
  }
  for (int l = 0; l < model.size(); ++l) {
    const Link& link = model.links[l];
    const double length = link.tip.norm();
    if (length < 1e-6) continue;
    const Eigen::Vector3d axis_rest = link.tip / length;
    const Eigen::Vector3d e1 = axis_rest.unitOrthogonal(), e2 = axis_rest.cross(e1);
    const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
    const Eigen::Vector3d a = camera.to_camera(kin.joint[l]);
    const Eigen::Vector3d b = camera.to_camera(kin.tip[l]);
    const Eigen::Vector3d e = b - a;
    const double ee = e.dot(e);
    const double r0 = link.radius_joint, r1 = link.radius_tip;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const Eigen::Vector3d d((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1.0);
        const double dd = d.dot(d), de = d.dot(e), da = d.dot(a), ea = e.dot(a);
        const double den = dd * ee - de * de;
        double t = den > 1e-12 ? (de * da - dd * ea) / den : 0.0;
        if (t < 0 || t > 1) continue;  // open-ended cylinders
        const Eigen::Vector3d c = a + t * e;
        const double s = d.dot(c) / dd;
        const double dist2 = (s * d - c).squaredNorm();
        const double r = r0 + t * (r1 - r0);
        if (s <= 0 || dist2 >= r * r) continue;
        const double sf = s - std::sqrt((r * r - dist2) / dd);
        const float z = static_cast<float>(sf * d.z());
        float& zb = depth[static_cast<size_t>(y) * camera.width + x];
        if (z >= zb) continue;
        zb = z;
        // Surface point in the link's rest frame -> texture coordinates.
        const Eigen::Vector3d pc = sf * d;
        const Eigen::Vector3d pw =
            Rc.transpose() * (pc - camera.world_to_camera.topRightCorner<3, 1>());
        const Eigen::Vector3d local = kin.rotation[l].transpose() * (pw - kin.joint[l]);
        const double sa = local.dot(axis_rest) / length;
        const double phi = std::atan2(local.dot(e2), local.dot(e1));
        image.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(
            255 * (plain.count(link.name) ? 0.8 : synthetic_texture(l, sa, phi, length)));
      }
    }
  }
  if (occluder_u >= 0) {
    const int half = camera.width / 16;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = std::max(0, int(occluder_u) - half);
           x < std::min(camera.width, int(occluder_u) + half); ++x) {
        // Textured both ways, the texture moving with the bar (as kagami-bench-solve's).
        const double g = 0.55 + 0.25 * std::sin(0.35 * y) * std::cos(0.5 * (x - occluder_u));
        image.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(255 * g);
      }
    }
  }
  return image;
}

// A body shaped like a motion-capture skeleton rather than the default rig: 22 links with
// other names, a five-link spine and neck, clavicles, hinge knees and elbows (about the rest
// X axis), fixed toes and hands, eight levels deep, masses from volume x density.
inline Model mocap_style_body() {
  using nlohmann::json;
  json links = json::array();
  auto add = [&](const char* name, const char* parent, std::array<double, 3> offset,
                 std::array<double, 3> tip, double r0, double r1, const char* dof = "ball") {
    json l = {{"name", name}, {"offset", offset}, {"tip", tip}, {"radii", {r0, r1}}, {"dof", dof}};
    l["parent"] = parent ? json(parent) : json(nullptr);
    if (std::string(dof) == "hinge") l["axis"] = {1, 0, 0};
    links.push_back(l);
  };
  add("hips", nullptr, {0, 0, 0}, {0, 0, 0.1}, 0.15, 0.14);
  add("lowerback", "hips", {0, 0, 0.1}, {0, 0, 0.12}, 0.14, 0.13);
  add("upperback", "lowerback", {0, 0, 0.12}, {0, 0, 0.12}, 0.14, 0.15);
  add("thorax", "upperback", {0, 0, 0.12}, {0, 0, 0.1}, 0.15, 0.13);
  add("neck", "thorax", {0, 0, 0.1}, {0, 0, 0.08}, 0.05, 0.05);
  add("head", "neck", {0, 0, 0.08}, {0, 0, 0.21}, 0.09, 0.08);
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1 : -1;
    auto n = [&](const char* base) { return (side == 0 ? std::string("l") : "r") + base; };
    const std::string clav = n("clavicle"), hum = n("humerus"), rad = n("radius"), hand = n("hand"),
                      fem = n("femur"), tib = n("tibia"), foot = n("foot"), toes = n("toes");
    add(clav.c_str(), "thorax", {s * 0.02, 0, 0.07}, {s * 0.16, 0, 0.01}, 0.05, 0.045);
    add(hum.c_str(), clav.c_str(), {s * 0.16, 0, 0.01}, {0, 0, -0.28}, 0.05, 0.04);
    add(rad.c_str(), hum.c_str(), {0, 0, -0.28}, {0, 0, -0.25}, 0.04, 0.032, "hinge");
    add(hand.c_str(), rad.c_str(), {0, 0, -0.25}, {0, 0, -0.09}, 0.035, 0.03, "fixed");
    add(fem.c_str(), "hips", {s * 0.09, 0, 0}, {0, 0, -0.43}, 0.075, 0.055);
    add(tib.c_str(), fem.c_str(), {0, 0, -0.43}, {0, 0, -0.42}, 0.05, 0.04, "hinge");
    add(foot.c_str(), tib.c_str(), {0, 0, -0.42}, {0, -0.13, -0.05}, 0.04, 0.035);
    add(toes.c_str(), foot.c_str(), {0, -0.13, -0.05}, {0, -0.05, 0}, 0.03, 0.025, "fixed");
  }
  return body_from_json(json{{"links", links}});
}

// synthetic_pose's swing on mocap_style_body's links.
inline Pose mocap_style_pose(const Model& model, int frame, double period = 40.0) {
  const double w = 2 * M_PI * frame / period;
  Pose pose = identity_pose(model);
  pose.root_position = Eigen::Vector3d(0.25 * std::sin(w * 0.25), 0.1 * std::sin(w * 0.15),
                                       model.rest_root_position.z() + 0.02 * std::cos(2 * w));
  pose.rotations[0] = axis_rotation(Eigen::Vector3d::UnitZ(), -0.3 * std::sin(w * 0.2));
  auto set = [&](const char* name, const Eigen::Quaterniond& q) {
    const int l = model.find(name);
    if (l >= 0) pose.rotations[l] = q;
  };
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(),
                        Z = Eigen::Vector3d::UnitZ();
  set("lfemur", axis_rotation(X, 0.45 * std::sin(w)) * axis_rotation(Y, -0.05));
  set("rfemur", axis_rotation(X, -0.45 * std::sin(w)) * axis_rotation(Y, 0.05));
  set("ltibia", axis_rotation(X, -0.35 * (1 - std::cos(w + 0.8))));
  set("rtibia", axis_rotation(X, -0.35 * (1 + std::cos(w + 0.8))));
  set("lfoot", axis_rotation(X, 0.2 * std::sin(w + 1.2)));
  set("rfoot", axis_rotation(X, -0.2 * std::sin(w + 1.2)));
  set("lclavicle", axis_rotation(Y, 0.08 * std::sin(w)));
  set("rclavicle", axis_rotation(Y, -0.08 * std::sin(w)));
  set("lhumerus", axis_rotation(X, -0.4 * std::sin(w)) * axis_rotation(Y, 0.2));
  set("rhumerus", axis_rotation(X, 0.4 * std::sin(w)) * axis_rotation(Y, -0.2));
  set("lradius", axis_rotation(X, 0.35 + 0.25 * std::sin(w + 0.5)));
  set("rradius", axis_rotation(X, 0.35 - 0.25 * std::sin(w + 0.5)));
  set("lowerback", axis_rotation(Z, 0.1 * std::sin(w)) * axis_rotation(X, 0.04 * std::sin(2 * w)));
  set("upperback", axis_rotation(Z, 0.08 * std::sin(w + 0.3)));
  set("thorax", axis_rotation(X, 0.05 * std::sin(w + 0.6)));
  set("neck", axis_rotation(X, 0.1 * std::sin(w * 0.5)));
  set("head", axis_rotation(Z, 0.25 * std::sin(w * 0.5)));
  return pose;
}

// Writes DIR/frames/%04d.png (frames 1..frames), DIR/truth.json and DIR/shot.json with
// keyframes every key_every frames (and the last frame). Returns the shot path.
// The body and its motion default to the 17-link body's walk-like swing.
inline std::string write_synthetic_clip(
    const std::string& dir, int frames, int width, int height, int key_every,
    const nlohmann::json& solver = {}, const Model& model = default_body(),
    const std::function<Pose(const Model&, int)>& motion =
        [](const Model& m, int f) { return synthetic_pose(m, f); },
    double azimuth_deg = 50, const std::function<double(int)>& occluder_u = nullptr,
    const std::set<std::string>& plain = {}) {
  namespace fs = std::filesystem;
  fs::create_directories(dir + "/frames");
  const Camera camera = synthetic_camera(width, height, azimuth_deg);
  Motion truth;
  truth.fps = 30;
  nlohmann::json keys = nlohmann::json::array();
  for (int f = 1; f <= frames; ++f) {
    MotionFrame mf;
    mf.frame = f;
    mf.pose = motion(model, f);
    truth.frames.push_back(mf);
    char name[64];
    std::snprintf(name, sizeof name, "/frames/%04d.png", f);
    cv::imwrite(dir + name,
                render_synthetic(model, camera, mf.pose, occluder_u ? occluder_u(f) : -1.0, plain));
    if ((f - 1) % key_every == 0 || f == frames) {
      nlohmann::json k = pose_to_json(model, mf.pose);
      k["frame"] = f;
      keys.push_back(k);
    }
  }
  compute_joints(model, truth);
  write_motion(dir + "/truth.json", model, truth);
  nlohmann::json shot = {{"format", "kagami-shot/1"},
                         {"footage", "frames/%04d.png"},
                         {"first_frame", 1},
                         {"frames", {1, frames}},
                         {"fps", 30},
                         {"camera", camera_to_json(camera)},
                         {"body", body_to_json(model)},
                         {"keyframes", keys},
                         {"solver", solver.is_null() ? nlohmann::json::object() : solver}};
  write_json_atomically(dir + "/shot.json", shot);
  return dir + "/shot.json";
}

}  // namespace kagami::testing
