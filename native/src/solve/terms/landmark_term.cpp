// The body landmarks (joint refinement): each target a pixel target of the point it stands for,
// through the point's chain, weighted by landmarks x visibility x presence x the frame's score,
// flat within landmark_dead_zone of the person's image height and, with landmark_track_cover,
// weaker where point tracks already hold the link that moves the point.
#include "solve/terms.hpp"

namespace kagami {

namespace {

// The points of link l that hold a track target at frame index fb.
int tracked_points(const JointLinkFrame& at, int l) {
  const PointTracks& tracks = at.d.tracks;
  if (tracks.targets.empty() || l < 0) return 0;
  int n = 0;
  for (int i = 0; i < static_cast<int>(at.m.points[l].size()); ++i)
    for (const TrackTarget& t : tracks.targets[at.fb][at.m.point_offset[l] + i])
      if (t.steps >= 0) {
        ++n;
        break;
      }
  return n;
}

}  // namespace

void collect_landmark_items(const JointLinkFrame& at, std::vector<ChainPixelItem>& items) {
  // Not at keys: the pose there is the artist's.
  if (at.d.landmarks.empty() || at.key) return;
  const SolverSettings& s = at.m.settings;
  const Camera& full = at.m.shot.camera;
  const Camera& fitted = at.d.camera();
  for (const LandmarkTarget& t : at.d.landmarks.targets[at.fb]) {
    if (t.link != at.c) continue;
    double gate = 1;
    if (s.landmark_track_cover > 0 && s.tracks > 0) {
      // A joint moves with its parent's rotation, a point further along the link with its own.
      const int mover = t.point.norm() < 1e-9 ? at.m.body.links[t.link].parent : t.link;
      gate = 1.0 / (1.0 + tracked_points(at, mover) / s.landmark_track_cover);
    }
    const Eigen::Vector2d target = pixel_in(full, fitted, t.u, t.v);
    items.push_back({t.point, target, s.landmarks * t.weight * gate, s.landmark_dead_zone * t.height_px});
  }
}

}  // namespace kagami
