// The cost terms, one adder each (solve/terms/*.cpp): what a term adds to a level's problem for one
// link, or to the joint refinement for one link at one frame. A builder (level_problem.cpp,
// joint_problem.cpp) owns the loops and calls the adders in a fixed order; Ceres' result depends on
// the order residual blocks are added in.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "solve/ceres_run.hpp"
#include "solve/chain.hpp"
#include "solve/costs.hpp"
#include "solve/data.hpp"
#include "solve/evidence.hpp"
#include "solve/model.hpp"

namespace kagami {

using BlockIds = std::vector<ceres::ResidualBlockId>;

// One link l of a problem.
struct LinkProblem {
  const SolveModel& m;
  SolveData& d;
  ceres::Problem& problem;
  int l;
  const Link& link() const { return m.body.links[l]; }
  bool root() const { return m.body.links[l].parent < 0; }
  // The parameter blocks of l's spline segment k.
  std::vector<double*> blocks(int k) const { return d.spline.link_blocks(m.body, l, k); }
  LinkBase base_at(int fi) const { return link_base_at(m, d, l, fi); }
};

// A foreground pixel the model leaves uncovered, assigned to the nearest link's capsule.
struct Uncovered {
  double u, v, radius;
  int link;
};

// Link l's share of a level's problem: the points it carries (its own and its descendants'), per
// frame each one's position in l's frame, whether it is visible and its pixel.
struct LevelLink : LinkProblem {
  explicit LevelLink(const LinkProblem& p) : LinkProblem(p) {}
  std::vector<std::pair<int, int>> carried;  // (owner link, point index)
  std::vector<std::vector<char>> visible;
  std::vector<std::vector<Eigen::Vector3d>> local;
  std::vector<std::vector<Eigen::Vector2d>> pixel;
  const std::vector<std::vector<Uncovered>>* uncovered = nullptr;  // per frame (silhouette)
  double point_weight = 1;                                         // 1 / points_per_link

  // Carried point c at frame index fi, frame f of segment k.
  PosedPoint posed(int c, int fi, int k, int f) const {
    return {local[fi][c], base_at(fi), d.spline.segment_at(k, f)};
  }
  // Every frame f (but the keys, with `skip_keys`) as fn(f, its index, its segment k, k's blocks).
  template <class Fn>
  void for_each_frame(bool skip_keys, Fn&& fn) const {
    for (int f = m.begin; f <= m.end; ++f) {
      if (skip_keys && m.is_key(f)) continue;
      const int k = d.spline.segment(f);
      fn(f, f - m.begin, k, blocks(k));
    }
  }
  // Every pair of consecutive frames (f - 1, f) as fn(f, index of f - 1, index of f, the segment k
  // holding f - 1, k's blocks).
  template <class Fn>
  void for_each_pair(Fn&& fn) const {
    for (int f = m.begin + 1; f <= m.end; ++f) {
      const int k = d.spline.segment(f - 1);
      fn(f, f - 1 - m.begin, f - m.begin, k, blocks(k));
    }
  }
};

// Terms of the level-by-level pass, for one link.
void add_photometric_term(const LevelLink& t, BlockIds& ids);
void add_foreground_term(const LevelLink& t, BlockIds& ids);
void add_flow_term(const LevelLink& t, BlockIds& ids);
void add_silhouette_term(const LevelLink& t, BlockIds& ids);
void add_track_term(const LevelLink& t, BlockIds& ids);
void add_anchor_term(const LevelLink& t, BlockIds& ids);
// The silhouette's uncovered pixels of every frame but the keys, at the current views.
std::vector<std::vector<Uncovered>> uncovered_pixels(const SolveModel& m, const SolveData& d);

// Terms of both passes, for one link over the whole range.
void add_torque_term(const LinkProblem& t, BlockIds& ids);
void add_depth_prior_term(const LinkProblem& t, BlockIds& ids);
void add_pose_prior_term(const LinkProblem& t, BlockIds& ids);
// Keeps free quaternion knots near unit length and holds the keyframes' values constant.
void add_norm_term(const LinkProblem& t, BlockIds& ids);
// The four above in the order both passes add them.
void add_link_terms(const LinkProblem& t, TermIds& ids);

// What the joint refinement knows of every point at every frame, at the pose it starts from.
struct JointViews {
  std::vector<std::vector<char>> visible;           // [frame][point]
  std::vector<std::vector<Eigen::Vector2d>> pixel;  // [frame][point], fitted level
};

// The joint refinement at frame f for link c (a point's pixel is a function of its chain).
struct JointLinkFrame {
  const SolveModel& m;
  SolveData& d;
  ceres::Problem& problem;
  const JointViews& views;
  int f, fb;  // frame and its index
  bool key;   // f is a keyframe
  int c;      // the link
  double point_weight;
  // The chain root ... c at frame `frame`, its segments' blocks added to `cb`.
  ChainFrame chain(int frame, ChainBlocks& cb) const;
};
// One point i of link c at that frame.
struct JointPoint {
  const JointLinkFrame& at;
  int i, pi;  // the point's index on its link and among all points
  const Eigen::Vector3d& point() const { return at.m.points[at.c][i].rest; }
};

// The background pull's frame: its targets and the distances that count (full-resolution px).
struct PullTargets {
  const BackgroundPull* masks = nullptr;
  PullFrame frame;
  double min = 0, reach = 0;
};
PullTargets pull_targets(const SolveModel& m, SolveData& d, int f);
// Per-point parts of the joint refinement, in the order the builder calls them.
void collect_pull_item(const JointPoint& p, const PullTargets& pull,
                       std::vector<ChainPixelItem>& items);
void collect_track_items(const JointPoint& p, std::vector<ChainPixelItem>& items);
void add_still_term(const JointPoint& p, BlockIds& ids);
void collect_flow_item(const JointPoint& p, std::vector<ChainPixelItem>& items);
void add_joint_anchor_term(const JointPoint& p, BlockIds& ids);
// The body landmarks link c carries at this frame (solve/landmark_evidence.hpp).
void collect_landmark_items(const JointLinkFrame& at, std::vector<ChainPixelItem>& items);
// One block of pixel items at this frame (`to_next`: a flow, from f to f + 1).
void add_pixel_group(const JointLinkFrame& at, std::vector<ChainPixelItem>& items, double sigma,
                     bool to_next, BlockIds& ids);
// The chain root ... link at `frame` on the current spline, its segments' blocks added to `cb`.
ChainFrame chain_frame(const Model& body, Spline& spline, int link, int frame, ChainBlocks& cb);
// The floor term over the whole range (after every frame's points).
void add_floor_term(const SolveModel& m, SolveData& d, ceres::Problem& problem, BlockIds& ids);

}  // namespace kagami
