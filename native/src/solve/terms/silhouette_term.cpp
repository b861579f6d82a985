// The silhouette (silhouette > 0): every foreground pixel the model at its current pose leaves
// uncovered is assigned to the nearest link capsule (within silhouette_reach) and pulls it over
// itself (Cauchy loss).
#include <algorithm>

#include "solve/terms.hpp"

namespace kagami {

std::vector<std::vector<Uncovered>> uncovered_pixels(const SolveModel& m, const SolveData& d) {
  const SolverSettings& s = m.settings;
  std::vector<std::vector<Uncovered>> out(m.frames());
  if (s.silhouette <= 0 || d.fitted.masks.empty()) return out;
  const Camera& camera = d.camera();
  const int n = m.body.size();
  std::vector<Eigen::Vector2d> a(n), b(n);
  std::vector<double> ra(n), rb(n);
  std::vector<char> ok(n);
  for (int f = m.begin; f <= m.end; ++f) {
    if (m.is_key(f)) continue;
    const FrameView& v = d.views[f - m.begin];
    for (int l = 0; l < n; ++l) {
      double za, zb;
      ok[l] = camera.project(v.kin.joint[l], &a[l].x(), &a[l].y(), &za) &&
              camera.project(v.kin.tip[l], &b[l].x(), &b[l].y(), &zb) && za > 1e-3 && zb > 1e-3;
      if (!ok[l]) continue;
      ra[l] = m.body.links[l].radius_joint * camera.fx / za;
      rb[l] = m.body.links[l].radius_tip * camera.fx / zb;
    }
    const cv::Mat& mask = d.fitted.masks[f - m.begin];
    const int stride = s.silhouette_stride;
    for (int y = stride / 2; y < mask.rows; y += stride) {
      const unsigned char* row = mask.ptr<unsigned char>(y);
      for (int x = stride / 2; x < mask.cols; x += stride) {
        if (!row[x] || v.ids.at(x, y) >= 0) continue;
        const Eigen::Vector2d p(x, y);
        double best = s.silhouette_reach;
        int best_link = -1;
        double best_radius = 0;
        for (int l = 0; l < n; ++l) {
          if (!ok[l]) continue;
          const Eigen::Vector2d e = b[l] - a[l];
          const double t = std::clamp((p - a[l]).dot(e) / (e.squaredNorm() + 1e-9), 0.0, 1.0);
          const double radius = ra[l] + t * (rb[l] - ra[l]);
          const double dist = (a[l] + t * e - p).norm() - radius;
          if (dist < best) best = dist, best_link = l, best_radius = radius;
        }
        if (best_link >= 0)
          out[f - m.begin].push_back({double(x), double(y), best_radius, best_link});
      }
    }
  }
  return out;
}

void add_silhouette_term(const LevelLink& t, BlockIds& ids) {
  const SolverSettings& s = t.m.settings;
  if (s.silhouette <= 0) return;
  t.for_each_frame(false, [&](int f, int fb, int k, const std::vector<double*>& b) {
    const FrameView& v = t.d.views[fb];
    const Eigen::Matrix3d& Rl = v.kin.rotation[t.l];
    const Eigen::Vector3d& pl = v.kin.joint[t.l];
    const LinkBase base = t.base_at(fb);
    const SegmentAt seg = t.d.spline.segment_at(k, f);
    for (const Uncovered& px : (*t.uncovered)[fb]) {
      // The capsules of the links this level carries: its own, and its subtree's with
      // subtree_points.
      if (s.subtree_points ? !t.m.body.in_subtree(px.link, t.l) : px.link != t.l) continue;
      const Eigen::Vector3d ea = Rl.transpose() * (v.kin.joint[px.link] - pl);
      const Eigen::Vector3d eb = Rl.transpose() * (v.kin.tip[px.link] - pl);
      ceres::CostFunction* cost =
          posed_link_cost<1, SilhouetteTerm>(t.link(), PosedPair{{ea, base, seg}, {eb, base, seg}},
                                             &t.d.camera(), SilhouetteRule{px.u, px.v, px.radius});
      ceres::LossFunction* loss = new ceres::ScaledLoss(new ceres::CauchyLoss(s.silhouette_sigma),
                                                        s.silhouette, ceres::TAKE_OWNERSHIP);
      ids.push_back(t.problem.AddResidualBlock(cost, loss, b));
    }
  });
}

}  // namespace kagami
