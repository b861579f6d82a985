// The torque term (paper eq. 16, weight alpha): link l's joint torques by inverse dynamics over
// every frame triple, on the body reduced to l's ancestors and subtree, divided by the link's
// scale.
#include <cmath>

#include "solve/costs.hpp"
#include "solve/terms.hpp"

namespace kagami {

namespace {

// The three frames' segments of link l (and of the root's position), each block once.
void add_triple_segments(const LinkProblem& t, int f, LinkTorqueCost* fn, ChainBlocks& cb) {
  Spline& spline = t.d.spline;
  Track& rot = spline.rotation[t.l];
  Track& pos = spline.position;
  const TorqueModel& tm = t.m.torque_models[t.l];
  for (int i = 0; i < 3; ++i) {
    const int fi = f - 1 + i;
    fn->poses[i] = reduced_pose(tm, t.d.views[fi - t.m.begin].pose);
    const int k = spline.segment(fi);
    TrackAt& ra = fn->rotation[i];
    ra.t0 = spline.knots[k];
    ra.t1 = spline.knots[k + 1];
    ra.frame = fi;
    ra.p0 = cb.index_of(rot.value[k].data(), 4);
    ra.m0 = cb.index_of(rot.out(k), 4);
    ra.p1 = cb.index_of(rot.value[k + 1].data(), 4);
    ra.m1 = cb.index_of(rot.in(k + 1), 4);
    if (t.root()) {
      TrackAt& pa = fn->position[i];
      pa = ra;
      pa.p0 = cb.index_of(pos.value[k].data(), 3);
      pa.m0 = cb.index_of(pos.out(k), 3);
      pa.p1 = cb.index_of(pos.value[k + 1].data(), 3);
      pa.m1 = cb.index_of(pos.in(k + 1), 3);
    }
  }
}

}  // namespace

void add_torque_term(const LinkProblem& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.alpha <= 0) return;
  const TorqueModel& tm = t.m.torque_models[t.l];
  const TorqueScale& scale = t.m.torque_scales[t.l];
  for (int f = t.m.begin + 1; f < t.m.end; ++f) {
    auto* fn = new LinkTorqueCost;
    fn->model = &tm.model;
    fn->link = tm.link;
    fn->H = 1.0 / t.m.shot.fps;
    for (int k = 0; k < 6; ++k) {
      const bool force = t.root() && k < 3;
      fn->weight[k] = std::sqrt(s.alpha) / (force ? scale.force : scale.torque);
    }
    ChainBlocks cb;
    add_triple_segments(t, f, fn, cb);
    const int nres = fn->residual_count();
    if (nres == 0) {
      delete fn;
      continue;
    }
    auto* cost = new ceres::DynamicAutoDiffCostFunction<LinkTorqueCost, 8>(fn);
    for (int size : cb.sizes) cost->AddParameterBlock(size);
    cost->SetNumResiduals(nres);
    ids.push_back(t.problem.AddResidualBlock(cost, nullptr, cb.blocks));
  }
}

}  // namespace kagami
