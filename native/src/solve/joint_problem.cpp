// The joint refinement (joint_iterations > 0): every link's spline at once, each point's pixel a
// function of its whole chain from the root, on the point tracks, the frame-to-frame flow, the
// still points, the background pull and (joint_anchor) the keyframes' appearance, with the floor,
// torque, depth, pose and norm terms.
#include "solve/problems.hpp"
#include "solve/terms.hpp"

namespace kagami {

namespace {

const std::vector<const char*> kJointReportOrder = {"tracks", "flow",           "anchor", "still",
                                                    "floor",  "torque",         "depth",  "pose",
                                                    "norm",   "background_pull", "landmarks"};

// Visibility and pixel of every point at every frame (current pose).
JointViews see_points(const SolveModel& m, const SolveData& d) {
  const int frames = m.frames();
  JointViews out;
  out.visible.assign(frames, std::vector<char>(m.point_count(), 0));
  out.pixel.assign(frames, std::vector<Eigen::Vector2d>(m.point_count()));
  for (int fi = 0; fi < frames; ++fi) {
    const FrameView& v = d.views[fi];
    for (int c = 0; c < m.body.size(); ++c) {
      for (int i = 0; i < static_cast<int>(m.points[c].size()); ++i) {
        double u, vv;
        if (!point_visible(m.body, d.camera(), v.kin, v.ids, c, m.points[c][i],
                           m.settings.min_facing, 2.0, &u, &vv))
          continue;
        out.visible[fi][m.point_offset[c] + i] = 1;
        out.pixel[fi][m.point_offset[c] + i] = Eigen::Vector2d(u, vv);
      }
    }
  }
  return out;
}

// Links in view between two keys but hidden at both: no track reaches them there (the report's
// unseen_at_keys).
void note_unseen(const SolveModel& m, const JointViews& views, SolveData& d) {
  const int frames = m.frames();
  std::vector<std::string> names;
  std::vector<std::vector<int>> shown(m.body.size(), std::vector<int>(frames, 0));
  for (int c = 0; c < m.body.size(); ++c) {
    names.push_back(m.body.links[c].name);
    for (int fi = 0; fi < frames; ++fi)
      for (int i = 0; i < static_cast<int>(m.points[c].size()); ++i)
        shown[c][fi] += views.visible[fi][m.point_offset[c] + i];
  }
  d.unseen = unseen_at_keys(names, shown, m.begin, m.key_frames);
  d.unseen_known = true;
}

// Link c at frame f: every point's per-point terms in turn, then the link's pixel groups.
void add_link_frame(const JointLinkFrame& at, const PullTargets& pull, TermIds& ids) {
  const SolverSettings& s = at.m.settings;
  std::vector<ChainPixelItem> track_items, flow_items, pull_items;
  for (int i = 0; i < static_cast<int>(at.m.points[at.c].size()); ++i) {
    const JointPoint p{at, i, at.m.point_offset[at.c] + i};
    collect_pull_item(p, pull, pull_items);
    collect_track_items(p, track_items);
    add_still_term(p, ids["still"]);
    collect_flow_item(p, flow_items);
    add_joint_anchor_term(p, ids["anchor"]);
  }
  add_pixel_group(at, track_items, s.track_sigma, false, ids["tracks"]);
  add_pixel_group(at, pull_items, s.track_sigma, false, ids["background_pull"]);
  add_pixel_group(at, flow_items, s.flow_sigma, true, ids["flow"]);
  std::vector<ChainPixelItem> landmark_items;
  collect_landmark_items(at, landmark_items);
  add_pixel_group(at, landmark_items, s.landmark_sigma, false, ids["landmarks"]);
}

bool has_image_terms(TermIds& ids) {
  for (const char* name : {"tracks", "flow", "still", "anchor", "background_pull", "landmarks"})
    if (!ids[name].empty()) return true;
  return false;
}

}  // namespace

ChainFrame chain_frame(const Model& body, Spline& spline, int link, int f, ChainBlocks& cb) {
  ChainFrame cf;
  cf.chain = body.supports[link];
  const int k = spline.segment(f);
  cf.seg = spline.segment_at(k, f);
  Track& pos = spline.position;
  cf.pos = {cb.index_of(pos.value[k].data(), 3), cb.index_of(pos.out(k), 3),
            cb.index_of(pos.value[k + 1].data(), 3), cb.index_of(pos.in(k + 1), 3)};
  for (int a : cf.chain) {
    Track& t = spline.rotation[a];
    if (body.links[a].joint == JointType::Fixed) {
      double q[4];
      spline.evaluate(t, f, q);
      cf.rot.push_back({-1, -1, -1, -1});
      cf.fixed_q.emplace_back(q[0], q[1], q[2], q[3]);
    } else {
      cf.rot.push_back({cb.index_of(t.value[k].data(), 4), cb.index_of(t.out(k), 4),
                        cb.index_of(t.value[k + 1].data(), 4), cb.index_of(t.in(k + 1), 4)});
      cf.fixed_q.emplace_back(Eigen::Vector4d::Zero());
    }
  }
  return cf;
}

ChainFrame JointLinkFrame::chain(int frame, ChainBlocks& cb) const {
  return chain_frame(m.body, d.spline, c, frame, cb);
}

void add_pixel_group(const JointLinkFrame& at, std::vector<ChainPixelItem>& items, double sigma,
                     bool to_next, BlockIds& ids) {
  if (items.empty()) return;
  const double to_full = at.m.shot.camera.fx / at.d.camera().fx;
  ChainBlocks cb;
  ChainFrame fa = at.chain(at.f, cb);
  ChainFrame fbn;
  if (to_next) fbn = at.chain(at.f + 1, cb);
  ids.push_back(at.problem.AddResidualBlock(
      new ChainPixelGroupCost(&at.m.body, &at.d.camera(), std::move(fa), to_next ? &fbn : nullptr,
                              std::move(items), to_full, sigma, cb.sizes),
      nullptr, cb.blocks));
}

ProblemReport solve_joint(const SolveModel& m, SolveData& d) {
  ProblemSetup p(m, d, kJointReportOrder);
  const JointViews views = see_points(m, d);
  if (m.settings.tracks > 0) note_unseen(m, views, d);
  for (int f = m.begin; f <= m.end; ++f) {
    d.progress.check_cancel();
    const PullTargets pull = pull_targets(m, d, f);
    for (int c = 0; c < m.body.size(); ++c) {
      const JointLinkFrame at{m,           d,           p.problem, views,         f,
                              f - m.begin, m.is_key(f), c,         p.point_weight};
      add_link_frame(at, pull, p.ids);
    }
  }
  add_floor_term(m, d, p.problem, p.ids["floor"]);
  for (int l = 0; l < m.body.size(); ++l) {
    if (m.body.links[l].joint == JointType::Fixed) continue;
    add_link_terms(LinkProblem{m, d, p.problem, l}, p.ids);
  }
  ProblemReport rep;
  rep.joint = true;
  finish_problem(p, m, d, m.settings.joint_iterations, has_image_terms(p.ids), rep);
  return rep;
}

}  // namespace kagami
