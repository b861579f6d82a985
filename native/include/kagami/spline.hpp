// The keyframe spline (paper §4.2-4.3): cubic Hermite curves through the artist's keyframes,
// one 3-D track for the root position and one 4-D quaternion-component track per link.
#pragma once

#include <Eigen/Core>
#include <stdexcept>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/pose.hpp"

namespace kagami {

enum class TangentRule {
  Paper,       // eq. 10: normalised one-sided differences, scaled to each side's chord speed
  CatmullRom,  // (Q[k+1] - Q[k-1]) / (t[k+1] - t[k-1]) on non-uniform knots, one-sided at the ends
};

struct SplineError : std::runtime_error {
  using runtime_error::runtime_error;
};

struct HermiteTrack {                       // one D-dimensional cubic Hermite curve over frames
  std::vector<double> knots;                // frames, strictly increasing
  Eigen::MatrixXd value;                    // K x D
  Eigen::MatrixXd tangent_in, tangent_out;  // K x D, d value / d frame on each side
  int dim() const { return static_cast<int>(value.cols()); }
  // value (and the first / second derivatives per frame) at a frame; outside the knots the
  // curve holds its end value (Blender's constant extrapolation) with zero derivatives.
  // Each output points to dim() doubles.
  void evaluate(double frame, double* value, double* d1 = nullptr, double* d2 = nullptr) const;
  // Index k of the segment [knots[k], knots[k+1]] holding frame (clamped to [0, K-2]).
  int segment(double frame) const;
};

// Throws SplineError for fewer than 2 knots, knots not strictly increasing, non-finite values,
// or a values matrix whose row count differs from the knots'.
HermiteTrack make_track(const std::vector<double>& knots, const Eigen::MatrixXd& values,
                        TangentRule rule);

// One cubic Hermite segment from (t0, p0, m0) to (t1, p1, m1), tangents per unit of t:
// out = h00 p0 + h10 (t1 - t0) m0 + h01 p1 + h11 (t1 - t0) m1 with s = (t - t0) / (t1 - t0).
// At t = t0 the result is exactly p0 and at t = t1 exactly p1.
template <class T>
void hermite_segment(double t0, double t1, const T* p0, const T* m0, const T* p1, const T* m1,
                     int dim, double t, T* out) {
  const double h = t1 - t0;
  const double s = (t - t0) / h;
  const double s2 = s * s, s3 = s2 * s;
  const double h00 = 2 * s3 - 3 * s2 + 1, h10 = (s3 - 2 * s2 + s) * h;
  const double h01 = -2 * s3 + 3 * s2, h11 = (s3 - s2) * h;
  for (int d = 0; d < dim; ++d) out[d] = p0[d] * h00 + m0[d] * h10 + p1[d] * h01 + m1[d] * h11;
}

struct Keyframe {
  int frame;
  Pose pose;
};

struct MotionSpline {                  // what Blender shows as F-curves
  HermiteTrack root_position;          // D = 3
  std::vector<HermiteTrack> rotation;  // per link, D = 4: quaternion components w,x,y,z,
                                       // hemisphere-aligned key to key, normalised on evaluation
  Pose evaluate(const Model&, double frame) const;
};

// Throws SplineError for fewer than 2 keyframes, frames not strictly increasing (unsorted or
// duplicate: the message names both), or poses whose size does not match the model.
MotionSpline make_keyframe_spline(const Model&, const std::vector<Keyframe>&, TangentRule);

}  // namespace kagami
