// Model points belong on the person, not on the background (foreground > 0): residual 1 -
// foreground likelihood at every visible point of every frame but the keys.
#include "solve/terms.hpp"

namespace kagami {

void add_foreground_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.foreground <= 0) return;
  t.for_each_frame(true, [&](int f, int fb, int k, const std::vector<double*>& b) {
    for (size_t c = 0; c < t.carried.size(); ++c) {
      if (!t.visible[fb][c]) continue;
      ceres::CostFunction* cost = posed_link_cost<1, AnchorPhotometricTerm>(
          t.link(), t.posed(c, fb, k, f), &t.d.camera(),
          AnchorRule{t.d.fitted.foreground[fb].get(), 1.0});
      ceres::LossFunction* loss =
          new ceres::ScaledLoss(nullptr, s.foreground * t.point_weight, ceres::TAKE_OWNERSHIP);
      ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
    }
  });
}

}  // namespace kagami
