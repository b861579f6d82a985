// The motion solver's entry point (paper §4, METHOD.md): the keyframe spline alone, or the solve of
// solve/schedule.cpp on the shot's fixed description (solve/model.hpp) and its working state
// (solve/data.hpp).
#include "kagami/solver.hpp"

#include "kagami/footage_timing.hpp"
#include "solve/ceres_run.hpp"
#include "solve/data.hpp"
#include "solve/model.hpp"
#include "solve/report.hpp"
#include "solve/schedule.hpp"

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

}  // namespace

Motion solve_motion(const Shot& shot, const SolverSettings& settings, const SolveOptions& options) {
  if (options.interpolate_only) return keyframe_spline_motion(shot, settings);
  check_footage_frames(shot, options);
  const SolveModel model = make_solve_model(shot, settings);
  SolveData data(model, options);
  return run_schedule(model, data);
}

}  // namespace kagami
