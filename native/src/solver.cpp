// The motion solver's entry point (paper §4, METHOD.md): the keyframe spline alone, or the solve of
// solve/schedule.cpp on the shot's fixed description (solve/model.hpp) and its working state
// (solve/data.hpp), a long range window by window (solve/windows.hpp).
#include "kagami/solver.hpp"

#include "kagami/footage_timing.hpp"
#include "solve/ceres_run.hpp"
#include "solve/data.hpp"
#include "solve/model.hpp"
#include "solve/report.hpp"
#include "solve/schedule.hpp"
#include "solve/windows.hpp"

namespace kagami {

namespace {

// The baseline every result is measured against: the artist's keys interpolated.
Motion keyframe_spline_motion(const Shot& shot, const SolverSettings& settings) {
  const Clock::time_point start = Clock::now();
  const MotionSpline spline = make_keyframe_spline(shot.body, shot.keyframes, settings.tangents);
  Motion m;
  m.fps = shot.fps;
  for (int f = shot.frame_begin; f <= shot.frame_end; ++f) {
    MotionFrame mf;
    mf.frame = f;
    mf.pose = spline.evaluate(shot.body, f);
    m.frames.push_back(mf);
  }
  m.spline = spline;
  compute_joints(shot.body, m);
  m.report = interpolation_report_json(seconds_since(start), settings);
  return m;
}

// A shot that says how many images its frame numbers were made for (footage_frames) is solved
// only when the footage decodes to that many: else every keyed frame would show the solver
// another image than the one it was keyed on (variable-rate video read another way).
void check_footage_frames(const Shot& shot, const SolveOptions& options) {
  if (shot.footage_frames <= 0) return;
  SolveProgress p;
  p.stage = "footage";
  if (options.progress) options.progress(p);
  check_footage_image_count(shot.path + ": footage", shot.footage_path, shot.first_frame,
                            shot.footage_frames, options.cancel);
}

// Each window solved as a shot of its own range and keys (solve/windows.hpp), its progress a
// share of the bar by its frames, the landmarks (with their term) read or made once for the
// whole range.
Motion solve_in_windows(const Shot& shot, const SolverSettings& settings,
                        const SolveOptions& options,
                        const std::vector<std::pair<int, int>>& windows) {
  const Clock::time_point start = Clock::now();
  const double frames = shot.frame_end - shot.frame_begin;
  Landmarks landmarks;
  bool landmarks_made = false;
  if (settings.landmarks > 0) {
    const Progress progress(options, false);
    landmarks = shot_landmarks(shot, options.landmarks_path, options.models_dir, progress,
                               &landmarks_made);
  }
  Motion motion;
  SolveReport report;
  for (size_t i = 0; i < windows.size(); ++i) {
    const auto [begin, end] = windows[i];
    const Shot part = window_shot(shot, begin, end);
    SolveOptions o = options;
    if (options.progress) {
      const double from = (begin - shot.frame_begin) / frames, share = (end - begin) / frames;
      o.progress = [&, i, from, share, begin = begin, end = end](const SolveProgress& p) {
        SolveProgress q = p;
        q.fraction = from + share * p.fraction;
        q.window = static_cast<int>(i);
        q.windows = static_cast<int>(windows.size());
        q.window_begin = begin;
        q.window_end = end;
        options.progress(q);
      };
    }
    const SolveModel model = make_solve_model(part, settings);
    SolveData data(model, o);
    if (settings.landmarks > 0) data.given_landmarks = &landmarks;
    SolveReport r;
    Motion m = run_schedule(model, data, &r);
    const SolveReport::Window window{begin, end, r.seconds};
    if (i == 0) {
      motion = std::move(m);
      report = std::move(r);
      report.landmarks_made = landmarks_made;
    } else {
      append_window(motion, m);
      append_window_report(report, r);
    }
    report.windows.push_back(window);
  }
  report.seconds = seconds_since(start);
  motion.report = solve_report_json(report);
  return motion;
}

}  // namespace

Motion solve_motion(const Shot& shot, const SolverSettings& settings, const SolveOptions& options) {
  if (options.interpolate_only) return keyframe_spline_motion(shot, settings);
  check_footage_frames(shot, options);
  const std::vector<std::pair<int, int>> windows = solve_windows(shot, settings.window_frames);
  if (windows.size() > 1) return solve_in_windows(shot, settings, options, windows);
  const SolveModel model = make_solve_model(shot, settings);
  SolveData data(model, options);
  return run_schedule(model, data);
}

}  // namespace kagami
