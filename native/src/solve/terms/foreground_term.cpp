// Model points belong on the person, not on the background (foreground > 0):
// residual 1 - foreground likelihood at every visible point of every frame but
// the keys.
#include "solve/costs.hpp"
#include "solve/terms.hpp"

namespace kagami {

void add_foreground_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.foreground <= 0) return;
  const Spline& spline = t.d.spline;
  for (int f = t.m.begin; f <= t.m.end; ++f) {
    if (t.m.is_key(f)) continue;
    const int fb = f - t.m.begin;
    const int k = spline.segment(f);
    const auto b = t.blocks(k);
    for (size_t c = 0; c < t.carried.size(); ++c) {
      if (!t.visible[fb][c]) continue;
      ceres::CostFunction* cost = posed_link_cost<1, AnchorPhotometricTerm>(
          t.link(), t.local[fb][c], t.base_at(fb), spline.segment_at(k, f), &t.d.camera(),
          t.d.fitted.foreground[fb].get(), 1.0);
      ids.push_back(t.problem.AddResidualBlock(
          cost,
          new ceres::ScaledLoss(nullptr, s.foreground * t.point_weight, ceres::TAKE_OWNERSHIP), b));
    }
  }
}

}  // namespace kagami
