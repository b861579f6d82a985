// Auto Pose (kagami/autopose.hpp): one Ceres problem over the whole pose (root position, every
// link's quaternion on the unit sphere) with the image landmarks, the world landmarks relative to
// the hips, and pulls towards the neighbouring keys' pose and the rest pose.
#include "kagami/autopose.hpp"

#include <ceres/ceres.h>
#include <ceres/manifold.h>

#include <cmath>

#include "kagami/kinematics.hpp"
#include "solve/landmark_targets.hpp"

namespace kagami {

namespace {

constexpr int kLeftHip = 23, kRightHip = 24, kLeftShoulder = 11, kRightShoulder = 12;
constexpr int kNose = 0, kLeftEye = 2, kRightEye = 5, kLeftEar = 7, kRightEar = 8;

// Where BlazePose's landmarks sit against the rig points they are bound to, in the link's frame
// (the world's axes at rest: +x the person's left, -y forward, +z up). The shoulders are about
// 4 cm nearer the middle than the rig's shoulder joints. The face's points are bound to the
// head's middle, which is the cranium's: the nose is about 10 cm in front of it and 8.5 cm
// below, the eyes 8 cm in front and 5.5 below, the ears at the sides 6 cm below (default
// proportions, the vertical parts measured on renders, where they are across every ray); held
// at the middle, five points pulled the head down and forward by that much and bent the neck.
// The other landmarks start at the rig's points.
Eigen::Vector3d default_offset(const LandmarkBinding& b) {
  const double side = b.landmark == kLeftEye || b.landmark == kLeftEar ? 1.0 : -1.0;
  switch (b.landmark) {
    case kLeftShoulder:
    case kRightShoulder:
      return Eigen::Vector3d(b.base.x() > 0 ? -0.04 : 0.04, 0, 0);
    case kNose:
      return Eigen::Vector3d(0, -0.10, -0.085);
    case kLeftEye:
    case kRightEye:
      return Eigen::Vector3d(side * 0.03, -0.08, -0.055);
    case kLeftEar:
    case kRightEar:
      return Eigen::Vector3d(side * 0.075, 0.0, -0.06);
    default:
      return Eigen::Vector3d::Zero();
  }
}

struct Fit {
  const Model& model;
  const Camera& camera;
  std::vector<LandmarkBinding> bindings;
  std::vector<Eigen::Vector3d> point;    // per binding, in its link's frame (base + offset)
  std::vector<double> w2, w3;            // per binding: image and world weights (0: unused)
  std::vector<Eigen::Vector2d> pixel;    // per binding
  std::vector<Eigen::Vector3d> world;    // per binding, relative to the network's hip centre
  std::vector<Eigen::Vector4d> prior_q;  // per link (w, x, y, z); empty: no prior
  Eigen::Vector3d prior_root = Eigen::Vector3d::Zero();  // the prior's root position
  int hip_l = -1, hip_r = -1;            // binding indices of the hips (-1: none)
  PoseFitOptions options;
};

template <class T>
Eigen::Quaternion<T> link_quaternion(const Link& link, const T* q) {
  if (link.joint == JointType::Hinge) {
    const T s = q[1] * link.axis(0) + q[2] * link.axis(1) + q[3] * link.axis(2);
    return Eigen::Quaternion<T>(q[0], s * link.axis(0), s * link.axis(1), s * link.axis(2));
  }
  if (link.joint == JointType::Fixed) return Eigen::Quaternion<T>(T(1), T(0), T(0), T(0));
  return Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]);
}

// Cauchy's loss folded into a 2- or 3-vector residual: |r'|^2 = log(1 + |r|^2).
template <class T, int N>
void robust(const Eigen::Matrix<T, N, 1>& e, T* out) {
  const T n2 = e.squaredNorm() + T(1e-12);
  const T f = sqrt(log(T(1) + n2) / n2);
  for (int i = 0; i < N; ++i) out[i] = f * e(i);
}

struct FitCost {
  const Fit* fit;
  // The body's lowest surface above the floor, in floor_sigma units; 0 without a floor. The
  // surface, not the joints: a foot's joint and far end are on its axis, its radius above the
  // sole (the default body's 3.9 cm; held at the floor they sank the body by that much, which
  // the camera's rays turned into 3-9 cm of distance).
  template <class T>
  T floor_residual(const KinematicsT<T>& kin) const {
    if (!(fit->options.floor_sigma > 0)) return T(0);
    const Model& m = fit->model;
    T lowest = kin.joint[0](2) - T(m.links[0].radius_joint);
    for (size_t l = 0; l < kin.joint.size(); ++l) {
      const T joint = kin.joint[l](2) - T(m.links[l].radius_joint);
      const T tip = kin.tip[l](2) - T(m.links[l].radius_tip);
      if (joint < lowest) lowest = joint;
      if (tip < lowest) lowest = tip;
    }
    // Not robust: a body placed too far along the rays sinks through the floor by as much.
    return (lowest - T(fit->options.floor_z)) / T(fit->options.floor_sigma);
  }

  template <class T>
  bool operator()(T const* const* x, T* r) const {
    const Model& m = fit->model;
    PoseT<T> pose;
    pose.root_position = Eigen::Matrix<T, 3, 1>(x[0][0], x[0][1], x[0][2]);
    pose.rotations.resize(m.size());
    for (int l = 0; l < m.size(); ++l) pose.rotations[l] = link_quaternion(m.links[l], x[1 + l]);
    KinematicsT<T> kin;
    forward_kinematics(m, pose, kin);
    const int B = static_cast<int>(fit->bindings.size());
    std::vector<Eigen::Matrix<T, 3, 1>> c(B);
    for (int b = 0; b < B; ++b) {
      const LandmarkBinding& bd = fit->bindings[b];
      const Eigen::Matrix<T, 3, 1> p = kin.joint[bd.link] + kin.rotation[bd.link] * fit->point[b].cast<T>();
      c[b] = fit->camera.to_camera(p);
    }
    const bool hips = fit->hip_l >= 0 && fit->hip_r >= 0;
    const Eigen::Matrix<T, 3, 1> hip =
        hips ? Eigen::Matrix<T, 3, 1>((c[fit->hip_l] + c[fit->hip_r]) * T(0.5))
             : fit->camera.to_camera(kin.joint[0]);
    T* out = r;
    for (int b = 0; b < B; ++b, out += 5) {
      Eigen::Matrix<T, 2, 1> e2 = Eigen::Matrix<T, 2, 1>::Zero();
      if (fit->w2[b] > 0 && c[b](2) > T(0.05)) {
        const T u = T(fit->camera.fx) * c[b](0) / c[b](2) + T(fit->camera.cx);
        const T v = T(fit->camera.fy) * c[b](1) / c[b](2) + T(fit->camera.cy);
        e2 = Eigen::Matrix<T, 2, 1>(u - T(fit->pixel[b].x()), v - T(fit->pixel[b].y())) *
             T(std::sqrt(fit->w2[b]) / fit->options.pixel_sigma);
      }
      robust<T, 2>(e2, out);
      Eigen::Matrix<T, 3, 1> e3 = Eigen::Matrix<T, 3, 1>::Zero();
      if (fit->w3[b] > 0)
        e3 = (c[b] - hip - fit->world[b].cast<T>()) * T(std::sqrt(fit->w3[b]) / fit->options.world_sigma);
      robust<T, 3>(e3, out + 2);
    }
    *out++ = floor_residual(kin);
    // The neighbouring keys also say where the body is: what the image leaves open (its distance
    // along the rays) most of all.
    const double wroot = fit->prior_q.empty() || !(fit->options.prior_position_sigma > 0)
                             ? 0.0
                             : 1.0 / fit->options.prior_position_sigma;
    for (int i = 0; i < 3; ++i) *out++ = T(wroot) * (x[0][i] - T(fit->prior_root(i)));
    for (int l = 0; l < m.size(); ++l, out += 8) {
      const T* q = x[1 + l];
      const Eigen::Vector4d p = fit->prior_q.empty() ? Eigen::Vector4d(1, 0, 0, 0) : fit->prior_q[l];
      const double wp = fit->prior_q.empty() ? 0.0 : fit->options.prior_weight;
      const double wr = l == 0 ? 0.0 : fit->options.rest_weight;
      for (int i = 0; i < 4; ++i) {
        out[i] = T(wp) * (q[i] - T(p(i)));
        out[4 + i] = T(wr) * (q[i] - T(i == 0 ? 1.0 : 0.0));
      }
    }
    return true;
  }
};

Eigen::Vector4d wxyz(const Eigen::Quaterniond& q) { return Eigen::Vector4d(q.w(), q.x(), q.y(), q.z()); }

// Swaps the network's left and right landmarks (its facing taken the other way round).
LandmarkObservation mirrored(const LandmarkObservation& o, const std::vector<LandmarkBinding>& b) {
  LandmarkObservation s = o;
  for (const LandmarkBinding& bd : b) {
    if (bd.mirror < 0) continue;
    s.pixel[bd.landmark] = o.pixel[bd.mirror];
    s.world[bd.landmark] = o.world[bd.mirror];
    s.visibility[bd.landmark] = o.visibility[bd.mirror];
    s.presence[bd.landmark] = o.presence[bd.mirror];
  }
  return s;
}

void load_observation(Fit& fit, const LandmarkObservation& obs) {
  const int B = static_cast<int>(fit.bindings.size());
  fit.w2.assign(B, 0);
  fit.w3.assign(B, 0);
  fit.pixel.assign(B, Eigen::Vector2d::Zero());
  fit.world.assign(B, Eigen::Vector3d::Zero());
  const Eigen::Vector3d hip_world = 0.5 * (obs.world[kLeftHip] + obs.world[kRightHip]);
  for (int b = 0; b < B; ++b) {
    const int i = fit.bindings[b].landmark;
    const double w = obs.visibility[i] * obs.presence[i];
    if (!(w >= fit.options.min_visibility) || !obs.pixel[i].allFinite()) continue;
    fit.w2[b] = w;
    fit.pixel[b] = obs.pixel[i];
    if (obs.has_world && obs.world[i].allFinite()) {
      fit.w3[b] = w;
      fit.world[b] = obs.world[i] - hip_world;
    }
  }
}

// The rest pose turned as the world landmarks' hips and shoulders say (facing the camera when
// there are none), its hip centre on the landmarks' at the depth their torso's length gives.
Pose initial_pose(const Fit& fit, const LandmarkObservation& obs) {
  Pose pose = identity_pose(fit.model);
  const Eigen::Matrix3d Rc = fit.camera.world_to_camera.topLeftCorner<3, 3>();
  Eigen::Vector3d left(1, 0, 0), up(0, -1, 0);  // camera axes
  if (obs.has_world) {
    const Eigen::Vector3d l = obs.world[kLeftHip] - obs.world[kRightHip] +
                              obs.world[kLeftShoulder] - obs.world[kRightShoulder];
    const Eigen::Vector3d u = obs.world[kLeftShoulder] + obs.world[kRightShoulder] -
                              obs.world[kLeftHip] - obs.world[kRightHip];
    if (l.norm() > 1e-3 && u.norm() > 1e-3) left = l.normalized(), up = u.normalized();
  } else {
    left = Rc * Eigen::Vector3d(-1, 0, 0);  // facing the camera: the person's left on the image's right
    up = Rc * Eigen::Vector3d(0, 0, 1);
  }
  const Eigen::Vector3d x = left.normalized();
  const Eigen::Vector3d z = (up - up.dot(x) * x).normalized();
  Eigen::Matrix3d body_to_camera;
  body_to_camera << x, z.cross(x), z;
  pose.rotations[0] = Eigen::Quaterniond(Rc.transpose() * body_to_camera).normalized();
  // Depth: the rig's hip-to-shoulder length against the landmarks' in the image.
  const Eigen::Vector2d hip_px = 0.5 * (obs.pixel[kLeftHip] + obs.pixel[kRightHip]);
  const Eigen::Vector2d sh_px = 0.5 * (obs.pixel[kLeftShoulder] + obs.pixel[kRightShoulder]);
  const int chest = fit.model.find("upperarm_l");
  Kinematics rest;
  forward_kinematics(fit.model, pose, rest);
  double torso_m = 0.5;
  if (chest >= 0) torso_m = (rest.joint[chest] - rest.joint[0]).norm();
  const double px = std::max(10.0, (sh_px - hip_px).norm());
  const double depth = std::clamp(fit.camera.fx * torso_m / px, 0.5, 200.0);
  const Eigen::Vector3d ray((hip_px.x() - fit.camera.cx) / fit.camera.fx,
                            (hip_px.y() - fit.camera.cy) / fit.camera.fy, 1.0);
  const Eigen::Vector3d cam_hip = ray * depth;
  const Eigen::Matrix4d& M = fit.camera.world_to_camera;
  pose.root_position = Rc.transpose() * (cam_hip - M.topRightCorner<3, 1>());
  return pose;
}

// Moves `pose` along the camera's axes so that its hip centre projects onto the landmarks'.
void centre_on_hips(const Fit& fit, const LandmarkObservation& obs, Pose& pose) {
  Kinematics k;
  forward_kinematics(fit.model, pose, k);
  const Eigen::Vector3d c = fit.camera.to_camera(k.joint[0]);
  const Eigen::Vector2d hip_px = 0.5 * (obs.pixel[kLeftHip] + obs.pixel[kRightHip]);
  const Eigen::Vector3d want((hip_px.x() - fit.camera.cx) / fit.camera.fx * c.z(),
                             (hip_px.y() - fit.camera.cy) / fit.camera.fy * c.z(), c.z());
  pose.root_position += fit.camera.world_to_camera.topLeftCorner<3, 3>().transpose() * (want - c);
}

PoseFitResult solve_fit(Fit& fit, const Pose& start) {
  const Model& m = fit.model;
  std::vector<std::vector<double>> x(1 + m.size());
  x[0] = {start.root_position.x(), start.root_position.y(), start.root_position.z()};
  for (int l = 0; l < m.size(); ++l) {
    const Eigen::Vector4d q = wxyz(start.rotations[l].normalized());
    x[1 + l] = {q(0), q(1), q(2), q(3)};
  }
  auto* cost = new ceres::DynamicAutoDiffCostFunction<FitCost, 8>(new FitCost{&fit});
  for (auto& block : x) cost->AddParameterBlock(static_cast<int>(block.size()));
  cost->SetNumResiduals(5 * static_cast<int>(fit.bindings.size()) + 1 + 3 + 8 * m.size());
  ceres::Problem problem;
  std::vector<double*> blocks;
  for (auto& block : x) blocks.push_back(block.data());
  problem.AddResidualBlock(cost, nullptr, blocks);
  for (int l = 0; l < m.size(); ++l) problem.SetManifold(blocks[1 + l], new ceres::QuaternionManifold);
  ceres::Solver::Options opt;
  opt.max_num_iterations = fit.options.max_iterations;
  opt.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  PoseFitResult res;
  res.cost = summary.final_cost;
  res.pose = identity_pose(m);
  res.pose.root_position = Eigen::Vector3d(x[0][0], x[0][1], x[0][2]);
  for (int l = 0; l < m.size(); ++l)
    res.pose.rotations[l] = link_quaternion(m.links[l], x[1 + l].data()).normalized();
  Kinematics k;
  forward_kinematics(m, res.pose, k);
  double sum = 0;
  for (size_t b = 0; b < fit.bindings.size(); ++b) {
    if (fit.w2[b] <= 0) continue;
    double u, v;
    if (!fit.camera.project(binding_point(k, fit.bindings[b].link, fit.point[b]), &u, &v)) continue;
    sum += (Eigen::Vector2d(u, v) - fit.pixel[b]).squaredNorm();
    ++res.landmarks_used;
  }
  res.rms_px = res.landmarks_used ? std::sqrt(sum / res.landmarks_used) : 0.0;
  return res;
}

// The fit in two stages: the landmarks alone, then with the floor from there. The floor's pull is
// not robust (a body too far along the rays sinks through it by as much); from a start whose
// distance is off it dragged the body along the rays before the landmarks had placed it, into
// fits 16 px and 0.8 m off.
PoseFitResult solve_staged(Fit& fit, const Pose& start) {
  const double floor = fit.options.floor_sigma;
  if (!(floor > 0)) return solve_fit(fit, start);
  fit.options.floor_sigma = 0;
  const PoseFitResult free = solve_fit(fit, start);
  fit.options.floor_sigma = floor;
  return solve_fit(fit, free.pose);
}

}  // namespace

LandmarkObservation landmark_observation(const LandmarkFrame& frame) {
  LandmarkObservation o;
  o.found = frame.points.size() == static_cast<size_t>(kLandmarkCount);
  o.score = frame.score;
  o.has_world = o.found;
  for (int i = 0; i < kLandmarkCount; ++i) {
    if (!o.found) {
      o.pixel[i] = Eigen::Vector2d::Zero();
      o.world[i] = Eigen::Vector3d::Zero();
      continue;
    }
    const Landmark& p = frame.points[i];
    o.pixel[i] = p.image.head<2>();
    o.world[i] = p.world;
    o.visibility[i] = p.visibility;
    o.presence[i] = p.presence;
  }
  return o;
}

PoseFitResult fit_pose_to_landmarks(const Model& model, const Camera& camera,
                                    const LandmarkObservation& obs, const Pose* prior,
                                    const PoseFitOptions& options) {
  if (!obs.found) throw PoseFitError("no person was found in this frame");
  Fit fit{model, camera, bind_landmarks(model, nullptr), {}, {}, {}, {}, {}, {}, Eigen::Vector3d::Zero(), -1, -1, options};
  if (fit.bindings.empty())
    throw PoseFitError("the body has none of the links the landmarks map to (see docs/landmarks.md)");
  for (size_t b = 0; b < fit.bindings.size(); ++b) {
    fit.point.push_back(fit.bindings[b].base + default_offset(fit.bindings[b]));
    if (fit.bindings[b].landmark == kLeftHip) fit.hip_l = static_cast<int>(b);
    if (fit.bindings[b].landmark == kRightHip) fit.hip_r = static_cast<int>(b);
  }
  if (prior) {
    for (int l = 0; l < model.size(); ++l) fit.prior_q.push_back(wxyz(prior->rotations[l].normalized()));
    fit.prior_root = prior->root_position;
  }
  load_observation(fit, obs);
  int usable = 0;
  for (double w : fit.w2) usable += w > 0;
  const bool hips = fit.hip_l >= 0 && fit.hip_r >= 0 && fit.w2[fit.hip_l] > 0 && fit.w2[fit.hip_r] > 0;
  if (usable < 6 || !hips)
    throw PoseFitError("too few landmarks are visible in this frame (" + std::to_string(usable) +
                       " of " + std::to_string(fit.bindings.size()) + (hips ? "" : ", no hips") +
                       "): key it by hand");
  Pose start = prior ? *prior : initial_pose(fit, obs);
  if (prior) centre_on_hips(fit, obs, start);
  PoseFitResult res = solve_staged(fit, start);
  if (prior) {
    // The network may have taken the person's left for their right (seen from behind, turning):
    // the same fit with the sides swapped, and the better of the two. Held towards the keys,
    // a fit to swapped landmarks cannot turn round to them; it is a compromise that fits worse.
    load_observation(fit, mirrored(obs, fit.bindings));
    Pose again = *prior;
    centre_on_hips(fit, obs, again);
    PoseFitResult other = solve_staged(fit, again);
    if (other.cost < res.cost) {
      res = std::move(other);
      res.swapped = true;
      res.notes.push_back("the landmarks' left and right were swapped to agree with the neighbouring keys");
    }
  }
  return res;
}

}  // namespace kagami
