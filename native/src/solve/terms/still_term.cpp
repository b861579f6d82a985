// Still points (still > 0, joint refinement): where a point's track stands still in the image
// between f and f + 1, the point is kept still in space (weight exp(-(motion / still_speed)^2),
// motion the track's image motion as m/frame at the point's depth) — only on the links that reach
// the floor at the keys with still_floor_only, and only where the model agrees with the track at
// both frames: a track that slid onto the background stands still while the person moves on.
#include <cmath>

#include "solve/terms.hpp"

namespace kagami {

namespace {

// The model's pixel of the point at frame index fi is within still_reach of the track's.
bool near_track(const JointPoint& p, int fi, const TrackTarget& t) {
  const JointLinkFrame& at = p.at;
  const Camera& track_camera = at.d.tracks.camera;
  const Kinematics& kin = at.d.views[fi].kin;
  const Eigen::Vector3d x = kin.joint[at.c] + kin.rotation[at.c] * p.point();
  double u, v, z;
  if (!track_camera.project(x, &u, &v, &z)) return false;
  return std::hypot(u - t.u, v - t.v) * at.m.shot.camera.fx / track_camera.fx <
         at.m.settings.still_reach;
}

}  // namespace

void add_still_term(const JointPoint& p, BlockIds& ids) {
  const JointLinkFrame& at = p.at;
  const SolverSettings& s = at.m.settings;
  const PointTracks& tracks = at.d.tracks;
  if (s.still <= 0 || at.f >= at.m.end || tracks.targets.empty() ||
      (s.still_floor_only && !at.m.on_floor[at.c]))
    return;
  for (int slot = 0; slot < 2; ++slot) {
    const TrackTarget& t0 = tracks.targets[at.fb][p.pi][slot];
    const TrackTarget& t1 = tracks.targets[at.fb + 1][p.pi][slot];
    if (t0.steps < 0 || t1.steps < 0) continue;
    const Kinematics& k0 = at.d.views[at.fb].kin;
    const double depth =
        at.d.camera()
            .to_camera(Eigen::Vector3d(k0.joint[at.c] + k0.rotation[at.c] * p.point()))
            .z();
    const double moved =
        std::hypot(t1.u - t0.u, t1.v - t0.v) * std::max(depth, 0.1) / tracks.camera.fx;
    const double w = std::exp(-moved * moved / (s.still_speed * s.still_speed));
    if (w < 0.05) continue;
    if (!near_track(p, at.fb, t0) || !near_track(p, at.fb + 1, t1)) continue;
    ChainBlocks cb;
    ChainFrame fa = at.chain(at.f, cb);
    ChainFrame fbn = at.chain(at.f + 1, cb);
    ids.push_back(at.problem.AddResidualBlock(
        new ChainStillCost(&at.m.body, &at.d.camera(), std::move(fa), std::move(fbn), p.point(),
                           std::sqrt(s.still * w * at.point_weight), cb.sizes),
        nullptr, cb.blocks));
    break;  // one slot is enough
  }
}

}  // namespace kagami
