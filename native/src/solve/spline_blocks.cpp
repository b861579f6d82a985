// The solver's spline: knots, parameter blocks and their evaluation.
#include "solve/spline_blocks.hpp"

#include <algorithm>
#include <cmath>
#include <set>

namespace kagami {

namespace {

// Knots: the keyframes, the ends of the range, and (knot_spacing > 0) free knots between.
std::vector<int> solver_knots(const Shot& shot, int spacing, std::vector<char>* is_key) {
  std::set<int> keys;
  for (const Keyframe& k : shot.keyframes) keys.insert(k.frame);
  std::vector<int> anchors(keys.begin(), keys.end());
  if (anchors.front() > shot.frame_begin) anchors.insert(anchors.begin(), shot.frame_begin);
  if (anchors.back() < shot.frame_end) anchors.push_back(shot.frame_end);
  std::vector<int> knots;
  for (size_t i = 0; i + 1 < anchors.size(); ++i) {
    knots.push_back(anchors[i]);
    const int gap = anchors[i + 1] - anchors[i];
    if (spacing > 0) {
      const int pieces = std::max(1, static_cast<int>(std::lround(double(gap) / spacing)));
      for (int p = 1; p < pieces; ++p) {
        const int f = anchors[i] + static_cast<int>(std::lround(double(gap) * p / pieces));
        if (f > knots.back() && f < anchors[i + 1]) knots.push_back(f);
      }
    }
  }
  knots.push_back(anchors.back());
  is_key->assign(knots.size(), 0);
  for (size_t i = 0; i < knots.size(); ++i) (*is_key)[i] = keys.count(knots[i]) ? 1 : 0;
  return knots;
}

Track track_from(const HermiteTrack& h, const std::vector<int>& knots,
                 const std::vector<char>& is_key, bool tied) {
  Track t;
  t.dim = h.dim();
  t.tied = tied;
  const int K = static_cast<int>(knots.size());
  t.value.assign(K, std::vector<double>(t.dim));
  t.tin.assign(K, std::vector<double>(t.dim));
  t.tout.assign(K, std::vector<double>(t.dim));
  for (int k = 0; k < K; ++k) {
    const auto it = std::find(h.knots.begin(), h.knots.end(), double(knots[k]));
    if (is_key[k] && it != h.knots.end()) {
      const int j = static_cast<int>(it - h.knots.begin());
      for (int d = 0; d < t.dim; ++d) {
        t.value[k][d] = h.value(j, d);
        t.tin[k][d] = h.tangent_in(j, d);
        t.tout[k][d] = h.tangent_out(j, d);
        if (tied) t.tout[k][d] = 0.5 * (h.tangent_in(j, d) + h.tangent_out(j, d));
      }
    } else {
      std::vector<double> d1(t.dim);
      h.evaluate(knots[k], t.value[k].data(), d1.data());
      t.tin[k] = d1;
      t.tout[k] = d1;
    }
  }
  return t;
}

HermiteTrack hermite_of(const Spline& spline, const Track& t) {
  HermiteTrack h;
  const int K = spline.knot_count();
  h.knots.assign(spline.knots.begin(), spline.knots.end());
  h.value.resize(K, t.dim);
  h.tangent_in.resize(K, t.dim);
  h.tangent_out.resize(K, t.dim);
  for (int k = 0; k < K; ++k) {
    for (int d = 0; d < t.dim; ++d) {
      h.value(k, d) = t.value[k][d];
      h.tangent_in(k, d) = t.in(k)[d];
      h.tangent_out(k, d) = t.out(k)[d];
    }
  }
  return h;
}

}  // namespace

int Spline::segment(int frame) const {
  const auto it = std::upper_bound(knots.begin(), knots.end(), frame);
  int k = static_cast<int>(it - knots.begin()) - 1;
  return std::clamp(k, 0, knot_count() - 2);
}

void Spline::evaluate(const Track& t, int frame, double* out) const {
  const int k = segment(frame);
  hermite_segment<double>(knots[k], knots[k + 1], t.value[k].data(), t.out(k),
                          t.value[k + 1].data(), t.in(k + 1), t.dim, frame, out);
}

Pose Spline::pose(const Model& model, int frame) const {
  Pose pose;
  double x[4];
  evaluate(position, frame, x);
  pose.root_position = Eigen::Vector3d(x[0], x[1], x[2]);
  pose.rotations.resize(model.size());
  for (int l = 0; l < model.size(); ++l) {
    evaluate(rotation[l], frame, x);
    const Link& link = model.links[l];
    Eigen::Quaterniond q(x[0], x[1], x[2], x[3]);
    if (link.joint == JointType::Hinge) {
      const double s = x[1] * link.axis(0) + x[2] * link.axis(1) + x[3] * link.axis(2);
      q = Eigen::Quaterniond(x[0], s * link.axis(0), s * link.axis(1), s * link.axis(2));
    }
    const double n = q.norm();
    pose.rotations[l] =
        n > 1e-12 ? Eigen::Quaterniond(q.coeffs() / n) : Eigen::Quaterniond::Identity();
  }
  return pose;
}

MotionSpline Spline::motion_spline() const {
  MotionSpline s;
  s.root_position = hermite_of(*this, position);
  for (const Track& t : rotation) s.rotation.push_back(hermite_of(*this, t));
  return s;
}

std::vector<double*> Spline::link_blocks(const Model& body, int l, int k) {
  Track& rot = rotation[l];
  Track& pos = position;
  std::vector<double*> b;
  if (body.links[l].parent < 0) {
    b = {pos.value[k].data(), pos.out(k), pos.value[k + 1].data(), pos.in(k + 1)};
  }
  for (double* p : {rot.value[k].data(), rot.out(k), rot.value[k + 1].data(), rot.in(k + 1)})
    b.push_back(p);
  return b;
}

Spline solver_spline(const Shot& shot, const SolverSettings& settings,
                     const MotionSpline& initial) {
  Spline spline;
  spline.knots = solver_knots(shot, knot_spacing_frames(settings, shot.fps), &spline.is_key);
  const bool tied = settings.tangents == TangentRule::CatmullRom;
  spline.position = track_from(initial.root_position, spline.knots, spline.is_key, tied);
  for (const HermiteTrack& h : initial.rotation) {
    spline.rotation.push_back(track_from(h, spline.knots, spline.is_key, tied));
  }
  return spline;
}

}  // namespace kagami
