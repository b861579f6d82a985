// The motion solver (paper §4, METHOD.md): the keyframe spline's control points optimised
// against joint torques (alpha) and brightness constancy along the model's motion (beta), level
// by level from the pelvis outwards, with Kagami's additions set by SolverSettings.
#pragma once

#include <atomic>
#include <functional>
#include <string>

#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace kagami {

// What the solver is doing, for progress displays.
struct SolveProgress {
  std::string stage;    // "footage", "tracks", "solve", "finish"
  int pyramid = -1;     // image pyramid level being fitted
  int sweep = -1;       // level-by-level pass
  int level = -1;       // tree level being solved (0 = pelvis)
  int iteration = -1;   // Levenberg-Marquardt iteration within the level
  double cost = 0;      // current cost of the level's problem
  double fraction = 0;  // 0-1 estimate of the whole solve
  // A long range solved in windows (setting window_frames): which one (0-based) of how many, and
  // its frames; windows = 1 when solved at once.
  int window = 0, windows = 1, window_begin = 0, window_end = 0;
};

struct SolveOptions {
  bool interpolate_only = false;                       // the keyframe spline alone (the baseline)
  std::function<void(const SolveProgress&)> progress;  // called from the solving thread
  const std::atomic<bool>* cancel = nullptr;  // when set to true, solve_motion throws Cancelled
  // The landmark term (setting landmarks > 0): a kagami-landmarks/1 file used when it is fresh
  // for the shot, else made and (when a path is given) written there; the models' folder
  // (empty: default_models_dir()).
  std::string landmarks_path;
  std::string models_dir;
};

// Solves a shot (a range longer than the setting window_frames in windows split at keys, each
// solved alone and joined at its keys: solve/windows.hpp). The motion holds every frame of the shot's range, the optimised spline, the
// per-frame photometric error (mean |delta intensity| after the solve, 0-1 scale) and a report
// (seconds, iterations, per level the initial and final cost of every term). Throws Cancelled
// (footage.hpp) when cancelled, FootageError when the footage cannot be decoded.
Motion solve_motion(const Shot& shot, const SolverSettings& settings, const SolveOptions& options);

}  // namespace kagami
