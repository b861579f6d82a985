// The schedule of a solve, stage by stage.
#include "solve/schedule.hpp"

#include <algorithm>
#include <limits>

#include "solve/problems.hpp"
#include "solve/report.hpp"

namespace kagami {

namespace {

// The body landmarks (with the landmark term), the footage (at every pyramid level a stage needs)
// and, with flow, the point tracks.
void read_evidence(const SolveModel& m, SolveData& d, SolveReport& rep) {
  d.landmarks =
      landmark_evidence(m, d.landmarks_path, d.models_dir, d.progress, d.given_landmarks);
  const int max_pyramid =
      std::max({m.pyramid.front(), m.uses_flow() ? m.track_level() : 0, m.retracking() ? 1 : 0});
  d.progress.report("footage", -1, -1, -1, -1, 0, 0);
  const Clock::time_point t_footage = Clock::now();
  d.footage = read_footage(
      m.shot.footage_path, m.shot.first_frame, m.begin, m.end, max_pyramid,
      d.progress.cancel_flag(),
      [&](double f) { d.progress.report("footage", -1, -1, -1, -1, 0, 0.1 * f); },
      m.colour_level());
  rep.footage_seconds = seconds_since(t_footage);
  const Clock::time_point t_tracks = Clock::now();
  if (m.uses_flow()) compute_tracks(m, d.footage, d.spline, d.progress, nullptr, d.tracks);
  rep.track_seconds = seconds_since(t_tracks);
}

// The progress bar's units: every problem's iterations, plus one each.
int total_units(const SolveModel& m) {
  const SolverSettings& s = m.settings;
  int total = 0;
  if (m.level_pass()) {
    int solved_levels = 0;
    for (const auto& level : m.levels) solved_levels += !level.empty();
    total += static_cast<int>(m.pyramid.size()) * s.sweeps * solved_levels * (s.max_iterations + 1);
  }
  if (s.joint_iterations > 0) total += s.joint_iterations + 1;
  // With retrack, its second tracking pass counts as much as the joint refinement, and without a
  // level-by-level pass so does the first joint refinement it starts from.
  if (m.retracking()) total += (m.level_pass() ? 1 : 2) * (s.joint_iterations + 1);
  return total;
}

void add_problem(SolveReport& rep, const ProblemReport& problem) {
  rep.iterations += problem.iterations;
  rep.problems.push_back(problem);
}

// The paper's pass: coarse to fine, every sweep, every tree level from the pelvis outwards. Without
// it (max_iterations 0) the joint refinement starts from the keyframe spline, on the finest pyramid
// level's camera and images.
void level_pass(const SolveModel& m, SolveData& d, SolveReport& rep) {
  const std::atomic<bool>* cancel = d.progress.cancel_flag();
  if (!m.level_pass()) {
    d.fitted = fitted_images(m.shot.camera, d.footage, m.pyramid.back(), m.settings, cancel);
    return;
  }
  for (int pyramid : m.pyramid) {
    d.fitted = fitted_images(m.shot.camera, d.footage, pyramid, m.settings, cancel);
    for (int sweep = 0; sweep < m.settings.sweeps; ++sweep) {
      for (int r = 0; r < static_cast<int>(m.levels.size()); ++r) {
        if (m.levels[r].empty()) continue;
        add_problem(rep, solve_level(m, d, pyramid, sweep, r));
      }
    }
  }
}

// With retrack, the tracks again at full size, their optical flow started from the flow the motion
// so far predicts (a fast limb the first flow lost is searched for where that motion put it); the
// joint refinement fits these. The motion so far is the level pass's or, without one, a first joint
// refinement's on the first tracks.
void retrack(const SolveModel& m, SolveData& d, SolveReport& rep) {
  if (!m.level_pass()) add_problem(rep, solve_joint(m, d));
  compute_views(m, d);
  std::vector<Kinematics> predicted(m.frames());
  for (int i = 0; i < m.frames(); ++i) predicted[i] = d.views[i].kin;
  const Clock::time_point t_retrack = Clock::now();
  compute_tracks(m, d.footage, d.spline, d.progress, &predicted, d.tracks);
  d.progress.done_units += m.settings.joint_iterations + 1;
  rep.retrack_seconds = seconds_since(t_retrack);
}

// Mean |delta intensity| of the visible surface points between f and its neighbour.
double frame_error(const SolveModel& m, const SolveData& d, int f) {
  const int g = f > m.begin ? f - 1 : f + 1;
  if (g < m.begin || g > m.end) return std::numeric_limits<double>::quiet_NaN();
  const FrameView& vf = d.views[f - m.begin];
  const FrameView& vg = d.views[g - m.begin];
  const double min_facing = m.settings.min_facing;
  double sum = 0;
  int n = 0;
  for (int l = 0; l < m.body.size(); ++l) {
    for (const SurfacePoint& p : m.points[l]) {
      double uf, vf_, ug, vg_;
      if (!point_visible(m.body, d.camera(), vf.kin, vf.ids, l, p, min_facing, 2.0, &uf, &vf_))
        continue;
      if (!point_visible(m.body, d.camera(), vg.kin, vg.ids, l, p, min_facing, 2.0, &ug, &vg_))
        continue;
      sum += std::abs(d.fitted.image(f - m.begin).sample(uf, vf_) -
                      d.fitted.image(g - m.begin).sample(ug, vg_));
      ++n;
    }
  }
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

// The motion of the final spline, with each frame's photometric error on the finest fitted level.
Motion final_motion(const SolveModel& m, SolveData& d) {
  d.progress.report("finish", -1, -1, -1, -1, 0, 0.99);
  compute_views(m, d);
  Motion motion;
  motion.fps = m.shot.fps;
  for (int f = m.begin; f <= m.end; ++f) {
    MotionFrame mf;
    mf.frame = f;
    mf.pose = d.views[f - m.begin].pose;
    mf.error = frame_error(m, d, f);
    motion.frames.push_back(mf);
  }
  motion.spline = d.spline.motion_spline();
  compute_joints(m.body, motion);
  return motion;
}

void fill_track_report(const SolveModel& m, const SolveData& d, SolveReport& rep) {
  rep.uses_flow = m.uses_flow();
  rep.tracks = m.settings.tracks > 0;
  rep.retracking = m.retracking();
  rep.track_level = m.track_level();
  rep.track_finest_scales = d.tracks.finest_scales;
  rep.tracks_dropped_at_keys = d.tracks.dropped_at_keys;
  if (rep.uses_flow && rep.tracks) rep.track_targets = d.tracks.target_count();
  rep.unseen_known = d.unseen_known;
  rep.unseen = d.unseen;
}

void fill_landmark_report(const SolveModel& m, const SolveData& d, SolveReport& rep) {
  if (d.landmarks.empty()) return;
  rep.landmarks = true;
  rep.landmark_stats = d.landmarks.stats;
  rep.landmark_unbound = d.landmarks.unbound;
  rep.landmarks_made = d.landmarks.made;
  rep.landmark_seconds = d.landmarks.seconds;
  std::vector<Kinematics> poses;
  for (const FrameView& v : d.views) poses.push_back(v.kin);
  rep.landmark_px = landmark_agreement(m, d.landmarks, poses);
}

}  // namespace

Motion run_schedule(const SolveModel& m, SolveData& d, SolveReport* report) {
  const Clock::time_point start = Clock::now();
  SolveReport rep;
  read_evidence(m, d, rep);
  d.progress.total_units = total_units(m);
  level_pass(m, d, rep);
  if (m.settings.joint_iterations > 0) {
    if (m.retracking()) retrack(m, d, rep);
    add_problem(rep, solve_joint(m, d));
  }
  Motion motion = final_motion(m, d);
  rep.seconds = seconds_since(start);
  rep.frames = m.frames();
  rep.settings = m.settings;
  rep.knots = d.spline.knot_count();
  rep.pyramid_levels = m.pyramid;
  rep.knot_spacing_frames = knot_spacing_frames(m.settings, m.shot.fps);
  fill_track_report(m, d, rep);
  fill_landmark_report(m, d, rep);
  motion.report = solve_report_json(rep);
  if (report) *report = std::move(rep);
  return motion;
}

}  // namespace kagami
