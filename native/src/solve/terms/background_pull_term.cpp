// The background pull (background_pull > 0, joint refinement): at a frame that is not a key, a
// point of an arm, the neck or the head whose pixel the footage shows as trusted background is
// pulled to the nearest foreground pixel the model leaves uncovered, when that pixel is between
// background_pull_min and background_pull_reach times the person's image height away. Not the legs
// (their shadows are foreground too), the root or the trunk, unless background_pull_legs.
#include <algorithm>
#include <cmath>

#include "solve/terms.hpp"
#include "solve/tracks.hpp"

namespace kagami {

PullTargets pull_targets(const SolveModel& m, SolveData& d, int f) {
  PullTargets out;
  const SolverSettings& s = m.settings;
  if (s.background_pull <= 0) return out;
  out.masks = &background_pull(m, d);
  if (m.is_key(f)) return out;
  // Full-resolution px: background_pull_min and _reach times the person's height.
  const Kinematics& kin = d.views[f - m.begin].kin;
  const std::array<double, 4> box = image_box(m.body, kin, m.shot.camera);
  const double height = std::max(0.0, box[3] - box[1]);
  out.min = s.background_pull_min * height;
  out.reach = s.background_pull_reach * height;
  LinkIdBuffer ids;
  render_link_ids(m.body, out.masks->camera, kin, ids);
  out.frame = pull_frame(out.masks->foreground[f - m.begin], ids);
  return out;
}

void collect_pull_item(const JointPoint& p, const PullTargets& pull,
                       std::vector<ChainPixelItem>& items) {
  const JointLinkFrame& at = p.at;
  const SolveModel& m = at.m;
  const SolverSettings& s = m.settings;
  if (s.background_pull <= 0 || at.key || !at.views.visible[at.fb][p.pi]) return;
  const bool pulled = s.background_pull_legs || (m.body.links[at.c].parent >= 0 &&
                                                 !m.carries_floor_end[at.c] && !m.trunk[at.c]);
  if (!pulled) return;
  const BackgroundPull& masks = *pull.masks;
  const Camera& camera = at.d.camera();
  const Eigen::Vector2d& px = at.views.pixel[at.fb][p.pi];
  const Eigen::Vector2d q = pixel_in(camera, masks.camera, px.x(), px.y());
  const int x = static_cast<int>(std::lround(q.x())), y = static_cast<int>(std::lround(q.y()));
  const cv::Mat& fg = masks.foreground[at.fb];
  if (x < 0 || y < 0 || x >= fg.cols || y >= fg.rows || fg.at<unsigned char>(y, x) ||
      !masks.trusted.at<unsigned char>(y, x))
    return;
  const PullFrame& pf = pull.frame;
  const double distance = pf.distance.at<float>(y, x) * m.shot.camera.fx / masks.camera.fx;
  const int label = pf.label.at<int>(y, x);
  if (distance >= pull.min && distance <= pull.reach && label > 0 &&
      label < static_cast<int>(pf.at.size())) {
    const cv::Point target = pf.at[label];
    items.push_back({p.point(), pixel_in(masks.camera, camera, target.x, target.y),
                     s.background_pull * at.point_weight});
  }
}

}  // namespace kagami
