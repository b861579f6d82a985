// One tree level of the level-by-level pass (paper §4.4): its links' splines fitted with their
// ancestors held at the current motion, each link seeing the points it carries.
#include "solve/problems.hpp"
#include "solve/terms.hpp"

namespace kagami {

namespace {

// The level pass's own terms in the order they are added for each link, before the terms both
// passes fit (the report sums them in kLevelReportOrder's).
struct LevelTermAdder {
  const char* name;
  void (*add)(const LevelLink&, BlockIds&);
};
const LevelTermAdder kLevelTerms[] = {
    {"photometric", add_photometric_term},
    {"foreground", add_foreground_term},
    {"flow", add_flow_term},
    {"silhouette", add_silhouette_term},
    {"tracks", add_track_term},
    {"anchor", add_anchor_term},
};
const std::vector<const char*> kLevelReportOrder = {
    "photometric", "foreground", "anchor", "torque", "tracks",
    "flow",        "silhouette", "pose",   "depth",  "norm"};

// Visibility, the point in l's frame and its pixel, per frame, of every point l carries.
void see_carried_points(LevelLink& t) {
  const SolveModel& m = t.m;
  const int frames = m.frames();
  const size_t n = t.carried.size();
  t.visible.assign(frames, std::vector<char>(n, 0));
  t.local.assign(frames, std::vector<Eigen::Vector3d>(n));
  t.pixel.assign(frames, std::vector<Eigen::Vector2d>(n));
  for (int fi = 0; fi < frames; ++fi) {
    const FrameView& v = t.d.views[fi];
    const Eigen::Matrix3d& Rl = v.kin.rotation[t.l];
    const Eigen::Vector3d& pl = v.kin.joint[t.l];
    for (size_t c = 0; c < n; ++c) {
      const auto [d, i] = t.carried[c];
      const Eigen::Vector3d x = v.kin.joint[d] + v.kin.rotation[d] * m.points[d][i].rest;
      t.local[fi][c] = Rl.transpose() * (x - pl);
      double u, vv;
      if (!point_visible(m.body, t.d.camera(), v.kin, v.ids, d, m.points[d][i],
                         m.settings.min_facing, 2.0, &u, &vv))
        continue;
      t.visible[fi][c] = 1;
      t.pixel[fi][c] = Eigen::Vector2d(u, vv);
    }
  }
}

}  // namespace

ProblemReport solve_level(const SolveModel& m, SolveData& d, int pyramid, int sweep, int r) {
  ProblemSetup p(m, d, kLevelReportOrder);
  const std::vector<std::vector<Uncovered>> uncovered = uncovered_pixels(m, d);
  for (int l : m.levels[r]) {
    LevelLink t(LinkProblem{m, d, p.problem, l});
    t.carried = m.carried_points(l);
    t.uncovered = &uncovered;
    t.point_weight = p.point_weight;
    see_carried_points(t);
    for (const LevelTermAdder& term : kLevelTerms) term.add(t, p.ids[term.name]);
    add_link_terms(t, p.ids);
  }
  ProblemReport rep;
  rep.pyramid = pyramid;
  rep.sweep = sweep;
  rep.level = r;
  for (int l : m.levels[r]) rep.links.push_back(m.body.links[l].name);
  if (p.problem.NumResidualBlocks() == 0) {
    rep.residuals = residual_counts(p.problem, p.ids);
    rep.seconds = seconds_since(p.t0);
    d.progress.done_units += m.settings.max_iterations + 1;
    return rep;
  }
  finish_problem(p, m, d, m.settings.max_iterations, true, rep);
  return rep;
}

}  // namespace kagami
