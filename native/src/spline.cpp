// Keyframe spline (paper §4.2): Hermite tracks with the paper's eq. 10 tangents or Catmull-Rom,
// and the motion spline over the root position and every link's quaternion components.
#include "kagami/spline.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace kagami {

namespace {

std::string fmt(double x) {
  std::ostringstream s;
  s.precision(10);
  s << x;
  return s.str();
}

}  // namespace

int HermiteTrack::segment(double frame) const {
  const int k = static_cast<int>(knots.size());
  // Last knot <= frame, so a frame on a knot starts that knot's segment (exact key values).
  auto it = std::upper_bound(knots.begin(), knots.end(), frame);
  int s = static_cast<int>(it - knots.begin()) - 1;
  return std::clamp(s, 0, k - 2);
}

void HermiteTrack::evaluate(double frame, double* out, double* d1, double* d2) const {
  const int D = dim();
  const int K = static_cast<int>(knots.size());
  if (K < 2 || value.rows() != K)
    throw SplineError("HermiteTrack::evaluate: track has fewer than 2 knots");
  if (frame < knots.front() || frame > knots.back()) {
    const int k = frame < knots.front() ? 0 : K - 1;
    for (int d = 0; d < D; ++d) {
      out[d] = value(k, d);
      if (d1) d1[d] = 0;
      if (d2) d2[d] = 0;
    }
    return;
  }
  // Exactly on the end knots the end segment (u = 0 or 1) gives the key value and the curve's
  // one-sided derivatives.
  const int s = segment(frame);
  const double t0 = knots[s], t1 = knots[s + 1], h = t1 - t0;
  const double u = (frame - t0) / h;
  const double u2 = u * u, u3 = u2 * u;
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2,
               h11 = u3 - u2;
  for (int d = 0; d < D; ++d) {
    const double p0 = value(s, d), p1 = value(s + 1, d);
    const double m0 = tangent_out(s, d) * h, m1 = tangent_in(s + 1, d) * h;
    out[d] = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1;
    if (d1)
      d1[d] = ((6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * p1 +
               (3 * u2 - 2 * u) * m1) /
              h;
    if (d2)
      d2[d] =
          ((12 * u - 6) * p0 + (6 * u - 4) * m0 + (-12 * u + 6) * p1 + (6 * u - 2) * m1) / (h * h);
  }
}

HermiteTrack make_track(const std::vector<double>& knots, const Eigen::MatrixXd& values,
                        TangentRule rule) {
  const int K = static_cast<int>(knots.size());
  if (K < 2) throw SplineError("spline: needs at least 2 keys, got " + std::to_string(K));
  if (values.rows() != K)
    throw SplineError("spline: " + std::to_string(values.rows()) + " values for " +
                      std::to_string(K) + " keys");
  for (int k = 0; k < K; ++k) {
    if (!std::isfinite(knots[k]))
      throw SplineError("spline: key " + std::to_string(k) + " frame is not finite");
    if (k > 0 && !(knots[k] > knots[k - 1]))
      throw SplineError("spline: key frames must be strictly increasing: key " +
                        std::to_string(k - 1) + " at frame " + fmt(knots[k - 1]) + ", key " +
                        std::to_string(k) + " at frame " + fmt(knots[k]) +
                        (knots[k] == knots[k - 1] ? " (duplicate)" : " (unsorted)"));
    if (!values.row(k).allFinite())
      throw SplineError("spline: key " + std::to_string(k) + " value is not finite");
  }
  HermiteTrack track;
  track.knots = knots;
  track.value = values;
  const int D = static_cast<int>(values.cols());
  track.tangent_in.setZero(K, D);
  track.tangent_out.setZero(K, D);
  // Chord velocity of segment k (k -> k+1), per frame.
  auto chord = [&](int k) -> Eigen::RowVectorXd {
    return (values.row(k + 1) - values.row(k)) / (knots[k + 1] - knots[k]);
  };
  if (rule == TangentRule::CatmullRom) {
    for (int k = 0; k < K; ++k) {
      Eigen::RowVectorXd m;
      if (k == 0)
        m = chord(0);
      else if (k == K - 1)
        m = chord(K - 2);
      else
        m = (values.row(k + 1) - values.row(k - 1)) / (knots[k + 1] - knots[k - 1]);
      track.tangent_in.row(k) = m;
      track.tangent_out.row(k) = m;
    }
  } else {
    // Eq. 10: the direction l_k is the normalised one-sided difference (forward at the first key,
    // backward elsewhere); each side's tangent is l_k scaled to that side's chord speed
    // |Q[k+1] - Q[k]| / (t[k+1] - t[k]), so a segment never overshoots by more than its chord.
    for (int k = 0; k < K; ++k) {
      const Eigen::RowVectorXd diff = k == 0
                                          ? Eigen::RowVectorXd(values.row(1) - values.row(0))
                                          : Eigen::RowVectorXd(values.row(k) - values.row(k - 1));
      const double len = diff.norm();
      const Eigen::RowVectorXd l =
          len > 0 ? Eigen::RowVectorXd(diff / len) : Eigen::RowVectorXd::Zero(D);
      if (k > 0) track.tangent_in.row(k) = l * chord(k - 1).norm();
      if (k < K - 1) track.tangent_out.row(k) = l * chord(k).norm();
    }
    track.tangent_in.row(0) = track.tangent_out.row(0);
    track.tangent_out.row(K - 1) = track.tangent_in.row(K - 1);
  }
  return track;
}

Pose MotionSpline::evaluate(const Model& model, double frame) const {
  if (rotation.size() != model.links.size())
    throw SplineError("MotionSpline::evaluate: spline has " + std::to_string(rotation.size()) +
                      " rotation tracks, body has " + std::to_string(model.links.size()) +
                      " links");
  Pose pose;
  double p[4];
  root_position.evaluate(frame, p);
  pose.root_position = Eigen::Vector3d(p[0], p[1], p[2]);
  pose.rotations.resize(model.links.size());
  for (size_t i = 0; i < model.links.size(); ++i) {
    rotation[i].evaluate(frame, p);
    Eigen::Quaterniond q(p[0], p[1], p[2], p[3]);
    const double norm = q.norm();
    if (norm > 1e-12)
      q.coeffs() /= norm;
    else
      q.setIdentity();
    pose.rotations[i] = q;
  }
  return pose;
}

MotionSpline make_keyframe_spline(const Model& model, const std::vector<Keyframe>& keys,
                                  TangentRule rule) {
  const int K = static_cast<int>(keys.size());
  if (K < 2)
    throw SplineError("keyframes: at least 2 are needed for a spline, got " + std::to_string(K));
  std::vector<double> knots(K);
  for (int k = 0; k < K; ++k) {
    knots[k] = keys[k].frame;
    if (k > 0 && keys[k].frame <= keys[k - 1].frame)
      throw SplineError(
          "keyframes[" + std::to_string(k) + "].frame: " + std::to_string(keys[k].frame) +
          (keys[k].frame == keys[k - 1].frame ? " duplicates" : " comes before") + " keyframes[" +
          std::to_string(k - 1) + "].frame " + std::to_string(keys[k - 1].frame) +
          " (frames must be strictly increasing)");
    if (keys[k].pose.rotations.size() != model.links.size())
      throw SplineError("keyframes[" + std::to_string(k) + "]: pose has " +
                        std::to_string(keys[k].pose.rotations.size()) + " rotations, body has " +
                        std::to_string(model.links.size()) + " links");
  }
  MotionSpline spline;
  Eigen::MatrixXd root(K, 3);
  for (int k = 0; k < K; ++k) root.row(k) = keys[k].pose.root_position.transpose();
  spline.root_position = make_track(knots, root, rule);
  spline.rotation.reserve(model.links.size());
  for (size_t i = 0; i < model.links.size(); ++i) {
    Eigen::MatrixXd quats(K, 4);
    Eigen::Vector4d previous;
    for (int k = 0; k < K; ++k) {
      const Eigen::Quaterniond& r = keys[k].pose.rotations[i];
      Eigen::Vector4d c(r.w(), r.x(), r.y(), r.z());
      const double norm = c.norm();
      if (!(norm > 0) || !std::isfinite(norm))
        throw SplineError("keyframes[" + std::to_string(k) + "]: rotation of '" +
                          model.links[i].name + "' is not a quaternion");
      c /= norm;
      // The same rotation on the hemisphere of the previous key, so the components interpolate
      // along the short way and never through a sign flip.
      if (k > 0 && c.dot(previous) < 0) c = -c;
      quats.row(k) = c.transpose();
      previous = c;
    }
    spline.rotation.push_back(make_track(knots, quats, rule));
  }
  return spline;
}

}  // namespace kagami
