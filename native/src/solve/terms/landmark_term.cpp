// The body landmarks (joint refinement): each target a pixel target of the point it stands for,
// through the point's chain, weighted by landmarks x visibility x presence x the frame's score.
#include "solve/terms.hpp"

namespace kagami {

void collect_landmark_items(const JointLinkFrame& at, std::vector<ChainPixelItem>& items) {
  // Not at keys: the pose there is the artist's.
  if (at.d.landmarks.empty() || at.key) return;
  const Camera& full = at.m.shot.camera;
  const Camera& fitted = at.d.camera();
  for (const LandmarkTarget& t : at.d.landmarks.targets[at.fb]) {
    if (t.link != at.c) continue;
    const Eigen::Vector2d target = pixel_in(full, fitted, t.u, t.v);
    items.push_back({t.point, target, at.m.settings.landmarks * t.weight});
  }
}

}  // namespace kagami
