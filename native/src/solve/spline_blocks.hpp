// The solver's spline: the keyframe spline's control points as Ceres parameter blocks, with free
// knots between the keys (knot_spacing), evaluated on doubles between solves.
#pragma once

#include <vector>

#include "kagami/body.hpp"
#include "kagami/pose.hpp"
#include "kagami/shot.hpp"
#include "kagami/spline.hpp"
#include "solve/photometric.hpp"

namespace kagami {

// One track of the solver's spline, its control points as Ceres parameter blocks: per knot a value
// block and tangent blocks (one shared block when the tangents are tied, i.e. C1).
struct Track {
  int dim = 0;
  bool tied = true;
  std::vector<std::vector<double>> value, tin, tout;
  double* in(int k) { return tied ? tout[k].data() : tin[k].data(); }
  const double* in(int k) const { return tied ? tout[k].data() : tin[k].data(); }
  double* out(int k) { return tout[k].data(); }
  const double* out(int k) const { return tout[k].data(); }
};

struct Spline {
  std::vector<int> knots;
  std::vector<char> is_key;
  Track position;
  std::vector<Track> rotation;

  int knot_count() const { return static_cast<int>(knots.size()); }
  // Segment [knots[k], knots[k+1]] holding frame (the one starting at it when on a knot).
  int segment(int frame) const;
  // Segment k evaluated at frame f.
  SegmentAt segment_at(int k, int f) const {
    return {double(knots[k]), double(knots[k + 1]), double(f)};
  }
  void evaluate(const Track& t, int frame, double* out) const;
  Pose pose(const Model& model, int frame) const;
  MotionSpline motion_spline() const;
  // The parameter blocks of link l's segment k: (the root's position segment, then) its rotation
  // segment p0, m0, p1, m1.
  std::vector<double*> link_blocks(const Model& body, int l, int k);
};

// The solver's spline started from the keyframe spline `initial`: knots at the keys, the ends of
// the range and (knot_spacing) free knots between; tangents tied unless the paper's rule.
Spline solver_spline(const Shot& shot, const SolverSettings& settings, const MotionSpline& initial);

}  // namespace kagami
