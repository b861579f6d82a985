// The depth priors: monocular footage hardly sees depth, so between the first and the last key
// camera depths stay at the keyframe spline's. Before the first key and after the last the spline
// stands still while the person may not, so there the depth is left to the footage and the torque
// term.
#include <cmath>

#include "solve/costs.hpp"
#include "solve/terms.hpp"

namespace kagami {

namespace {

// depth_prior: the root's joint and far end, and (unless depth_prior_root_only) every link's far
// end, or with depth_prior_trunk the trunk links' too.
void add_depth_prior(const LinkProblem& t, BlockIds& ids) {
  const Link& link = t.link();
  const double w = std::sqrt(t.m.settings.depth_prior);
  const Camera& camera = t.d.camera();
  const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d tc = camera.world_to_camera.topRightCorner<3, 1>();
  for (int f : t.m.frames_between_keys()) {
    const int fb = f - t.m.begin;
    const int k = t.d.spline.segment(f);
    const auto b = t.blocks(k);
    const SegmentAt seg = t.d.spline.segment_at(k, f);
    const Kinematics& kin0 = t.m.initial_kin[fb];
    const double tip_z = (Rc * kin0.tip[t.l] + tc).z();
    if (t.root()) {
      const double joint_z = (Rc * kin0.joint[t.l] + tc).z();
      ids.push_back(t.problem.AddResidualBlock(
          posed_link_cost<1, DepthPriorTerm>(
              link, PosedPoint{Eigen::Vector3d::Zero(), t.base_at(fb), seg}, w, joint_z),
          nullptr, b));
    }
    if (t.root() || link.tip.norm() > 1e-6) {
      ids.push_back(
          t.problem.AddResidualBlock(posed_link_cost<1, DepthPriorTerm>(
                                         link, PosedPoint{link.tip, t.base_at(fb), seg}, w, tip_z),
                                     nullptr, b));
    }
  }
}

// depth_prior_limbs: the other links but the legs (the arms, neck and head): the far end's camera
// depth *relative to the link's joint* stays at the keyframe spline's. A link nearly square to the
// viewing ray shows almost the same length in the image whichever way it leans along the ray, so
// fitting its image leaves that lean to noise; the parent's own depth is left free. Not the legs:
// their lean is what the footage (with the floor and still terms) does show — a leg turns in depth
// above a planted foot.
void add_limb_depth_prior(const LinkProblem& t, BlockIds& ids) {
  const Link& link = t.link();
  const double w = std::sqrt(t.m.settings.depth_prior_limbs);
  const Eigen::Matrix3d Rc = t.d.camera().world_to_camera.topLeftCorner<3, 3>();
  for (int f : t.m.frames_between_keys()) {
    const int fb = f - t.m.begin;
    const int k = t.d.spline.segment(f);
    const Kinematics& kin0 = t.m.initial_kin[fb];
    const double lean = (Rc * (kin0.tip[t.l] - kin0.joint[t.l])).z();
    const LinkBase base = t.base_at(fb);
    ids.push_back(t.problem.AddResidualBlock(
        posed_link_cost<1, DepthPriorTerm>(link,
                                           PosedPoint{link.tip, base, t.d.spline.segment_at(k, f)},
                                           w, base.translation.z() + lean),
        nullptr, t.blocks(k)));
  }
}

}  // namespace

void add_depth_prior_term(const LinkProblem& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  const bool root = t.root();
  if (s.depth_prior > 0 &&
      (root || !s.depth_prior_root_only || (s.depth_prior_trunk && t.m.trunk[t.l]))) {
    add_depth_prior(t, ids);
  } else if (s.depth_prior_limbs > 0 && !root && t.link().tip.norm() > 1e-6 &&
             !t.m.carries_floor_end[t.l]) {
    add_limb_depth_prior(t, ids);
  }
}

}  // namespace kagami
