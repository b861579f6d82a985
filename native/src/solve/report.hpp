// The solve's report: a plain struct filled by the schedule, written as JSON (the motion file's
// "report", docs/solver.md) here and nowhere else.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kagami/settings.hpp"
#include "solve/ceres_run.hpp"
#include "solve/landmark_targets.hpp"
#include "solve/unseen.hpp"

namespace kagami {

struct SolveReport {
  double seconds = 0, footage_seconds = 0, track_seconds = 0, retrack_seconds = 0;
  int frames = 0, iterations = 0, knots = 0, knot_spacing_frames = 0;
  SolverSettings settings;
  std::vector<int> pyramid_levels;
  std::vector<ProblemReport> problems;  // in the order solved
  bool uses_flow = false, tracks = false, retracking = false;
  int track_level = 0;
  std::vector<int> track_finest_scales;
  int tracks_dropped_at_keys = 0;
  long track_targets = 0;
  bool unseen_known = false;
  std::vector<UnseenAtKeys> unseen;
  bool landmarks = false;  // the landmark term was on
  LandmarkTargetStats landmark_stats;
  std::vector<std::string> landmark_unbound;
  bool landmarks_made = false;
  double landmark_seconds = 0;
  std::vector<double> landmark_px;  // per frame; NaN where none
  struct Window {
    int begin = 0, end = 0;
    double seconds = 0;
  };
  std::vector<Window> windows;  // the ranges solved apart, when more than one
};

nlohmann::json problem_report_json(const ProblemReport& rep);
nlohmann::json solve_report_json(const SolveReport& rep);
// The report of the keyframe spline alone (--interpolate-only).
nlohmann::json interpolation_report_json(double seconds, const SolverSettings& settings);

}  // namespace kagami
