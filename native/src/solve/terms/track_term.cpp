// Point tracks (tracks > 0): a point's pixel against where the flow carried it from a keyframe
// (Cauchy loss), weighted 1 / (1 + steps / track_halflife). Not gated by visibility at the current
// pose: the track was checked by the flow both ways, and a wrong pose must not hide the points that
// would correct it.
#include "solve/terms.hpp"
#include "solve/tracks.hpp"

namespace kagami {

void add_track_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  const PointTracks& tracks = t.d.tracks;
  if (s.tracks <= 0 || tracks.targets.empty()) return;
  const Camera& camera = t.d.camera();
  const double to_full = t.m.shot.camera.fx / camera.fx;  // fitted-level px -> full px
  t.for_each_frame(true, [&](int f, int fb, int k, const std::vector<double*>& b) {
    for (size_t c = 0; c < t.carried.size(); ++c) {
      const auto [d, i] = t.carried[c];
      for (const TrackTarget& target : tracks.targets[fb][t.m.point_offset[d] + i]) {
        if (target.steps < 0) continue;
        const Eigen::Vector2d px = pixel_in(tracks.camera, camera, target.u, target.v);
        const double weight = s.tracks * t.point_weight / (1.0 + target.steps / s.track_halflife);
        ceres::CostFunction* cost = posed_link_cost<2, TrackTerm>(
            t.link(), t.posed(c, fb, k, f), &camera, TrackRule{px.x(), px.y(), to_full});
        ceres::LossFunction* loss = new ceres::ScaledLoss(new ceres::CauchyLoss(s.track_sigma),
                                                          weight, ceres::TAKE_OWNERSHIP);
        ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
      }
    }
  });
}

void collect_track_items(const JointPoint& p, std::vector<ChainPixelItem>& items) {
  const JointLinkFrame& at = p.at;
  const SolverSettings& s = at.m.settings;
  const PointTracks& tracks = at.d.tracks;
  if (s.tracks <= 0 || at.key || tracks.targets.empty()) return;
  for (const TrackTarget& t : tracks.targets[at.fb][p.pi]) {
    if (t.steps < 0) continue;
    const Eigen::Vector2d target = pixel_in(tracks.camera, at.d.camera(), t.u, t.v);
    const double weight = s.tracks * at.point_weight / (1.0 + t.steps / s.track_halflife);
    items.push_back({p.point(), target, weight});
  }
}

}  // namespace kagami
