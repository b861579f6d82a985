// The pose prior (pose_prior > 0, ball joints): each joint's rotation kept near the directions its
// keyframes use, between the keys.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "solve/costs.hpp"
#include "solve/terms.hpp"

namespace kagami {

namespace {

// The two directions of the quaternion vector part link l's keyframe values use least, with their
// mean and spread. False when there is none to add.
bool pose_prior_of(const LinkProblem& t, PosePriorCost* out) {
  const SolverSettings& s = t.m.settings;
  if (s.pose_prior <= 0 || t.link().joint != JointType::Ball) return false;
  const Spline& spline = t.d.spline;
  const Track& track = spline.rotation[t.l];
  std::vector<Eigen::Vector3d> v;
  for (int k = 0; k < spline.knot_count(); ++k) {
    if (!spline.is_key[k]) continue;
    const Eigen::Vector4d q(track.value[k][0], track.value[k][1], track.value[k][2],
                            track.value[k][3]);
    v.push_back(q.tail<3>() / q.norm());
  }
  if (v.size() < 2) return false;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (const auto& x : v) M += x * x.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(M);  // ascending eigenvalues
  for (int i = 0; i < 2; ++i) {
    const Eigen::Vector3d a = eig.eigenvectors().col(i);
    double m = 0, m2 = 0;
    for (const auto& x : v) m += x.dot(a), m2 += x.dot(a) * x.dot(a);
    m /= v.size();
    const double spread = std::sqrt(std::max(0.0, m2 / v.size() - m * m));
    out->axis[i] = a;
    out->mean[i] = m;
    out->weight[i] = std::sqrt(s.pose_prior) / (spread + s.pose_prior_spread);
  }
  return true;
}

}  // namespace

void add_pose_prior_term(const LinkProblem& t, BlockIds& ids) {
  PosePriorCost prior;
  if (!pose_prior_of(t, &prior)) return;
  for (int f = t.m.begin; f <= t.m.end; ++f) {
    if (t.m.is_key(f)) continue;
    const int k = t.d.spline.segment(f);
    const auto b = t.blocks(k);
    auto* fn = new PosePriorCost(prior);
    fn->seg = t.d.spline.segment_at(k, f);
    ids.push_back(t.problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PosePriorCost, 2, 4, 4, 4, 4>(fn), nullptr,
        std::vector<double*>(b.end() - 4, b.end())));
  }
}

}  // namespace kagami
