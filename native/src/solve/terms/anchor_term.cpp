// Appearance tied to the nearest keyframes' images (anchor > 0): a point visible at the frame and
// at the key keeps the intensity it has in the key's image (Tukey loss), weighted by how near the
// key is (anchor_keys). The joint refinement fits it through each point's chain with joint_anchor.
#include "solve/terms.hpp"

namespace kagami {

void add_anchor_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.anchor <= 0) return;
  const FittedImages& images = t.d.fitted;
  t.for_each_frame(false, [&](int f, int fb, int k, const std::vector<double*>& b) {
    for (const auto& [key, w] : t.m.anchors_of(f)) {
      if (w <= 0) continue;
      const int fk = key - t.m.begin;
      for (size_t c = 0; c < t.carried.size(); ++c) {
        if (!t.visible[fk][c] || !t.visible[fb][c]) continue;
        const double target = images.image(fk).sample(t.pixel[fk][c].x(), t.pixel[fk][c].y());
        ceres::CostFunction* cost = posed_link_cost<1, AnchorPhotometricTerm>(
            t.link(), t.posed(c, fb, k, f), &t.d.camera(), AnchorRule{&images.image(fb), target});
        ceres::LossFunction* loss =
            new ceres::ScaledLoss(new ceres::TukeyLoss(s.tukey_sigma),
                                  s.anchor * w * t.point_weight, ceres::TAKE_OWNERSHIP);
        ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
      }
    }
  });
}

void add_joint_anchor_term(const JointPoint& p, BlockIds& ids) {
  const JointLinkFrame& at = p.at;
  const SolverSettings& s = at.m.settings;
  if (!s.joint_anchor || s.anchor <= 0 || !at.views.visible[at.fb][p.pi]) return;
  const FittedImages& images = at.d.fitted;
  for (const auto& [kf, w] : at.m.anchors_of(at.f)) {
    const int fk = kf - at.m.begin;
    if (w <= 0 || !at.views.visible[fk][p.pi]) continue;
    const Eigen::Vector2d& px = at.views.pixel[fk][p.pi];
    const double target = images.image(fk).sample(px.x(), px.y());
    ChainBlocks cb;
    ChainFrame cf = at.chain(at.f, cb);
    ids.push_back(at.problem.AddResidualBlock(
        new ChainAnchorCost(&at.m.body, &at.d.camera(), std::move(cf), p.point(),
                            &images.image(at.fb), target, cb.sizes),
        new ceres::ScaledLoss(new ceres::TukeyLoss(s.tukey_sigma), s.anchor * w * at.point_weight,
                              ceres::TAKE_OWNERSHIP),
        cb.blocks));
  }
}

}  // namespace kagami
