// A long range solved in windows (setting window_frames): the range split at keys into stretches
// of about window_frames frames, each solved alone as a shot of its own range and keys, and the
// windows' motions joined at the keys they share. The keys are held in every solve, so a shared
// key's pose is the same in both windows; only its tangent differs on each side (each window's
// own), which the joined spline keeps as the key's in and out tangents. Memory then grows with
// the window, not with the range; a range of at most window_frames frames is one window, solved
// exactly as without windows.
#pragma once

#include <utility>
#include <vector>

#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "solve/report.hpp"

namespace kagami {

// The windows [begin, end] of a shot's range, in order, each after the first starting at the
// key the one before ends at: ceil(frames / window_frames) stretches of about equal length, each
// end the key nearest the even split (keys only from the second to the last but one, so every
// window holds at least two keys). One window, the whole range, when window_frames is 0, the
// range is no longer, or no key splits it.
std::vector<std::pair<int, int>> solve_windows(const Shot& shot, int window_frames);

// The shot cut to [begin, end] and the keys in it.
Shot window_shot(const Shot& shot, int begin, int end);

// Appends the next window's motion: its frames after the shared key, its spline's knots after it
// (the shared knot's out tangent the next window's; quaternion tracks turned to the hemisphere of
// the motion's end, which evaluates to the same rotations).
void append_window(Motion& motion, const Motion& next);

// The reports of consecutive windows as one: times, iterations and counts summed, problems and
// per-frame figures in order (the shared keys' once), the settings and levels of the first.
void append_window_report(SolveReport& report, const SolveReport& next);

}  // namespace kagami
