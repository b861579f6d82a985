// Writing the solve's report as JSON.
#include "solve/report.hpp"

#include <cmath>

namespace kagami {

namespace {

using json = nlohmann::json;

json costs_json(const TermCosts& costs) {
  json out = json::object();
  for (const auto& [name, cost] : costs.cost) out[name] = cost;
  out["total"] = costs.total;
  return out;
}

}  // namespace

json problem_report_json(const ProblemReport& rep) {
  json out = json::object();
  if (rep.joint) {
    out["joint"] = true;
  } else {
    out["pyramid"] = rep.pyramid;
    out["sweep"] = rep.sweep;
    out["level"] = rep.level;
    json names = json::array();
    for (const std::string& name : rep.links) names.push_back(name);
    out["links"] = names;
  }
  json residuals = json::object();
  for (const auto& [name, n] : rep.residuals) residuals[name] = n;
  out["residuals"] = residuals;
  out["initial"] = costs_json(rep.initial);
  out["final"] = costs_json(rep.final_costs);
  out["iterations"] = rep.iterations;
  if (!rep.termination.empty()) out["termination"] = rep.termination;
  out["seconds"] = rep.seconds;
  return out;
}

json solve_report_json(const SolveReport& rep) {
  json levels = json::array();
  for (const ProblemReport& p : rep.problems) levels.push_back(problem_report_json(p));
  json out = {{"seconds", rep.seconds},
              {"footage_seconds", rep.footage_seconds},
              {"track_seconds", rep.track_seconds},
              {"frames", rep.frames},
              {"iterations", rep.iterations},
              {"settings", settings_to_json(rep.settings)},
              {"knots", rep.knots},
              {"pyramid_levels", rep.pyramid_levels},
              {"knot_spacing_frames", rep.knot_spacing_frames},
              {"levels", levels}};
  if (rep.uses_flow) {
    out["track_level"] = rep.track_level;
    // DIS's finest scale for each stretch between keys (and the range's ends), in order.
    out["track_finest_scales"] = rep.track_finest_scales;
    if (rep.tracks) {
      out["tracks_dropped_at_keys"] = rep.tracks_dropped_at_keys;
      out["track_targets"] = rep.track_targets;
      if (rep.unseen_known) out["unseen_at_keys"] = unseen_to_json(rep.unseen);
    }
  }
  if (rep.retracking) out["retrack_seconds"] = rep.retrack_seconds;
  if (rep.landmarks) {
    json px = json::array();
    for (double x : rep.landmark_px) px.push_back(std::isfinite(x) ? json(x) : json(nullptr));
    out["landmarks"] = {{"made", rep.landmarks_made},
                        {"seconds", rep.landmark_seconds},
                        {"frames_used", rep.landmark_stats.frames_used},
                        {"swapped_sides", rep.landmark_stats.swapped_sides},
                        {"outliers", rep.landmark_stats.outliers},
                        {"key_offsets", rep.landmark_stats.key_offsets},
                        {"unbound", rep.landmark_unbound},
                        {"per_frame_px", px}};
  }
  if (rep.windows.size() > 1) {
    json windows = json::array();
    for (const SolveReport::Window& w : rep.windows)
      windows.push_back({{"frames", {w.begin, w.end}}, {"seconds", w.seconds}});
    out["windows"] = windows;
  }
  return out;
}

json interpolation_report_json(double seconds, const SolverSettings& settings) {
  return {{"seconds", seconds},
          {"interpolate_only", true},
          {"tangents", settings_to_json(settings)["tangents"]}};
}

}  // namespace kagami
