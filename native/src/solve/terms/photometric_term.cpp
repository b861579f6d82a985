// Brightness constancy between consecutive frames (paper eq. 14-15, weight
// beta): every point the link carries, visible at both frames, keeps its
// intensity (Tukey loss).
#include "solve/costs.hpp"
#include "solve/terms.hpp"

namespace kagami {

void add_photometric_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.beta <= 0) return;
  const Spline& spline = t.d.spline;
  for (int f = t.m.begin + 1; f <= t.m.end; ++f) {
    const int fa = f - 1 - t.m.begin, fb = f - t.m.begin;
    const int k = spline.segment(f - 1);
    const auto b = t.blocks(k);
    for (size_t c = 0; c < t.carried.size(); ++c) {
      if (!t.visible[fa][c] || !t.visible[fb][c]) continue;
      ceres::CostFunction* cost = posed_link_cost<1, PairPhotometricTerm>(
          t.link(), t.local[fa][c], t.local[fb][c], t.base_at(fa), t.base_at(fb),
          spline.segment_at(k, f - 1), spline.segment_at(k, f), &t.d.camera(),
          &t.d.fitted.image(fa), &t.d.fitted.image(fb));
      ceres::LossFunction* loss = new ceres::ScaledLoss(
          new ceres::TukeyLoss(s.tukey_sigma), s.beta * t.point_weight, ceres::TAKE_OWNERSHIP);
      ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
    }
  }
}

}  // namespace kagami
