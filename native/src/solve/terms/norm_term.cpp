// Free quaternion knots stay near unit length (the track is normalised on evaluation, so its scale
// is otherwise free); the artist's keyframe values never move, only handles and free knots do.
#include <cmath>

#include "solve/costs.hpp"
#include "solve/terms.hpp"

namespace kagami {

void add_norm_term(const LinkProblem& t, BlockIds& ids) {
  Spline& spline = t.d.spline;
  Track& rot = spline.rotation[t.l];
  Track& pos = spline.position;
  for (int k = 0; k < spline.knot_count(); ++k) {
    if (spline.is_key[k] || !t.problem.HasParameterBlock(rot.value[k].data())) continue;
    ids.push_back(t.problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<QuaternionNormCost, 1, 4>(
            new QuaternionNormCost{std::sqrt(t.m.settings.quaternion_norm)}),
        nullptr, rot.value[k].data()));
  }
  for (int k = 0; k < spline.knot_count(); ++k) {
    if (!spline.is_key[k]) continue;
    if (t.problem.HasParameterBlock(rot.value[k].data()))
      t.problem.SetParameterBlockConstant(rot.value[k].data());
    if (t.root() && t.problem.HasParameterBlock(pos.value[k].data()))
      t.problem.SetParameterBlockConstant(pos.value[k].data());
  }
}

}  // namespace kagami
