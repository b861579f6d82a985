// Brightness constancy between consecutive frames (paper eq. 14-15, weight beta): every point the
// link carries, visible at both frames, keeps its intensity (Tukey loss).
#include "solve/terms.hpp"

namespace kagami {

void add_photometric_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.beta <= 0) return;
  t.for_each_pair([&](int f, int fa, int fb, int k, const std::vector<double*>& b) {
    for (size_t c = 0; c < t.carried.size(); ++c) {
      if (!t.visible[fa][c] || !t.visible[fb][c]) continue;
      ceres::CostFunction* cost = posed_link_cost<1, PairPhotometricTerm>(
          t.link(), PosedPair{t.posed(c, fa, k, f - 1), t.posed(c, fb, k, f)}, &t.d.camera(),
          PhotometricRule{&t.d.fitted.image(fa), &t.d.fitted.image(fb)});
      ceres::LossFunction* loss = new ceres::ScaledLoss(
          new ceres::TukeyLoss(s.tukey_sigma), s.beta * t.point_weight, ceres::TAKE_OWNERSHIP);
      ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
    }
  });
}

}  // namespace kagami
