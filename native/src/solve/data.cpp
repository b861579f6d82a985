// The solve's changing state: views of the current spline and what is made from the footage.
#include "solve/data.hpp"

namespace kagami {

void compute_views(const SolveModel& m, SolveData& d) {
  d.views.resize(m.frames());
  for (int f = m.begin; f <= m.end; ++f) {
    FrameView& v = d.views[f - m.begin];
    v.pose = d.spline.pose(m.body, f);
    forward_kinematics(m.body, v.pose, v.kin);
    render_link_ids(m.body, d.camera(), v.kin, v.ids);
    v.ids.clear_depth();  // only the ids are looked up: half the bytes of a long shot's views
  }
}

LinkBase link_base_at(const SolveModel& m, const SolveData& d, int l, int fi) {
  const Link& link = m.body.links[l];
  if (link.parent < 0)
    return link_base(d.camera(), Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  const FrameView& v = d.views[fi];
  return link_base(d.camera(), v.kin.rotation[link.parent], v.kin.joint[l]);
}

const BackgroundPull& background_pull(const SolveModel& m, SolveData& d) {
  if (d.pull.foreground.empty())
    d.pull = background_pull_masks(m.shot.camera, d.footage, m.pull_level(), m.settings,
                                   d.progress.cancel_flag());
  return d.pull;
}

}  // namespace kagami
