// Frame-to-frame optical flow (flow > 0): the 2-D velocity of every visible point against the
// displacement the pair's dense flow gives where its two directions agree (Cauchy loss).
#include "solve/terms.hpp"
#include "solve/tracks.hpp"

namespace kagami {

void add_flow_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  const PointTracks& tracks = t.d.tracks;
  if (s.flow <= 0 || tracks.pair_flows.empty()) return;
  const Camera& camera = t.d.camera();
  const double to_full = t.m.shot.camera.fx / camera.fx;
  const double to_track = tracks.camera.fx / camera.fx;
  t.for_each_pair([&](int f, int fa, int fb, int k, const std::vector<double*>& b) {
    for (size_t c = 0; c < t.carried.size(); ++c) {
      if (!t.visible[fa][c]) continue;
      const Eigen::Vector2d pt =
          pixel_in(camera, tracks.camera, t.pixel[fa][c].x(), t.pixel[fa][c].y());
      Eigen::Vector2d d;
      if (!tracks.pair_flows[fa].at(pt, 4 * s.track_consistency, &d)) continue;
      d /= to_track;  // fitted-level pixels
      ceres::CostFunction* cost = posed_link_cost<2, PairFlowTerm>(
          t.link(), PosedPair{t.posed(c, fa, k, f - 1), t.posed(c, fb, k, f)}, &camera,
          FlowRule{{d.x(), d.y(), to_full}});
      ceres::LossFunction* loss = new ceres::ScaledLoss(
          new ceres::CauchyLoss(s.flow_sigma), s.flow * t.point_weight, ceres::TAKE_OWNERSHIP);
      ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
    }
  });
}

void collect_flow_item(const JointPoint& p, std::vector<ChainPixelItem>& items) {
  const JointLinkFrame& at = p.at;
  const SolverSettings& s = at.m.settings;
  const PointTracks& tracks = at.d.tracks;
  if (s.flow <= 0 || at.f >= at.m.end || tracks.pair_flows.empty() ||
      !at.views.visible[at.fb][p.pi])
    return;
  const Camera& camera = at.d.camera();
  const Eigen::Vector2d& px = at.views.pixel[at.fb][p.pi];
  const Eigen::Vector2d pt = pixel_in(camera, tracks.camera, px.x(), px.y());
  Eigen::Vector2d dd;
  if (tracks.pair_flows[at.fb].at(pt, 4 * s.track_consistency, &dd)) {
    dd /= tracks.camera.fx / camera.fx;
    items.push_back({p.point(), dd, s.flow * at.point_weight});
  }
}

}  // namespace kagami
