// The floor (floor > 0, joint refinement): a leaf link that reaches the floor at some keyframe (a
// foot, a hand on the ground) has the lower of its ends pulled to the lowest height that end
// reaches at the keys, when within floor_reach of it (Tukey: a raised foot is left alone); that
// moves it along its ray, the direction the footage does not see.
#include "solve/terms.hpp"

namespace kagami {

void add_floor_term(const SolveModel& m, SolveData& d, ceres::Problem& problem, BlockIds& ids) {
  const SolverSettings& s = m.settings;
  if (s.floor <= 0) return;
  for (const FloorEnd& end : m.floor_ends) {
    const int c = end.link;
    for (int f = m.begin; f <= m.end; ++f) {
      if (m.is_key(f)) continue;
      // The end nearer its lowest keyframe height at the current pose (a heel that lifts leaves the
      // toes down).
      const Kinematics& kin = d.views[f - m.begin].kin;
      const int e = kin.tip[c].z() - end.low[1] < kin.joint[c].z() - end.low[0] ? 1 : 0;
      const Eigen::Vector3d point = e ? m.body.links[c].tip : Eigen::Vector3d::Zero();
      ChainBlocks cb;
      ChainFrame cf = chain_frame(m.body, d.spline, c, f, cb);
      ids.push_back(
          problem.AddResidualBlock(new ChainHeightCost(&m.body, &d.camera(), std::move(cf), point,
                                                       end.low[e], 1.0, cb.sizes),
                                   new ceres::ScaledLoss(new ceres::TukeyLoss(s.floor_reach),
                                                         s.floor, ceres::TAKE_OWNERSHIP),
                                   cb.blocks));
    }
  }
}

}  // namespace kagami
