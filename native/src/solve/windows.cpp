// Splitting a long range into windows at keys and joining the windows' motions and reports.
#include "solve/windows.hpp"

#include <cmath>

namespace kagami {

std::vector<std::pair<int, int>> solve_windows(const Shot& shot, int window_frames) {
  const int begin = shot.frame_begin, end = shot.frame_end;
  const int frames = end - begin + 1;
  std::vector<int> splits;
  if (window_frames > 0 && frames > window_frames) {
    std::vector<int> candidates;  // every window keeps two keys or more
    for (size_t i = 1; i + 1 < shot.keyframes.size(); ++i) {
      const int k = shot.keyframes[i].frame;
      if (k > begin && k < end) candidates.push_back(k);
    }
    const int n = (frames + window_frames - 1) / window_frames;
    int last = begin;
    for (int i = 1; i < n; ++i) {
      const double target = begin + static_cast<double>(i) * (frames - 1) / n;
      int best = -1;
      for (int k : candidates)
        if (k > last && (best < 0 || std::abs(k - target) < std::abs(best - target))) best = k;
      if (best < 0) break;
      splits.push_back(best);
      last = best;
    }
  }
  std::vector<std::pair<int, int>> out;
  int a = begin;
  for (int s : splits) {
    out.emplace_back(a, s);
    a = s;
  }
  out.emplace_back(a, end);
  return out;
}

Shot window_shot(const Shot& shot, int begin, int end) {
  Shot out = shot;
  out.frame_begin = begin;
  out.frame_end = end;
  out.keyframes.clear();
  for (const Keyframe& k : shot.keyframes)
    if (k.frame >= begin && k.frame <= end) out.keyframes.push_back(k);
  return out;
}

namespace {

// `next` after `track`, sharing its first knot with track's last; returns the sign next's values
// were multiplied by (-1: a quaternion track turned to track's hemisphere).
double append_track(HermiteTrack& track, const HermiteTrack& next, bool quaternion) {
  const int ka = static_cast<int>(track.knots.size()), kb = static_cast<int>(next.knots.size());
  const int dim = track.dim();
  const double sign = quaternion && track.value.row(ka - 1).dot(next.value.row(0)) < 0 ? -1 : 1;
  auto joined = [&](const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
    Eigen::MatrixXd out(ka + kb - 1, dim);
    out.topRows(ka) = a;
    out.bottomRows(kb - 1) = sign * b.bottomRows(kb - 1);
    return out;
  };
  Eigen::MatrixXd out_tangents = joined(track.tangent_out, next.tangent_out);
  out_tangents.row(ka - 1) = sign * next.tangent_out.row(0);
  track.value = joined(track.value, next.value);
  track.tangent_in = joined(track.tangent_in, next.tangent_in);
  track.tangent_out = out_tangents;
  track.knots.insert(track.knots.end(), next.knots.begin() + 1, next.knots.end());
  return sign;
}

}  // namespace

void append_window(Motion& motion, const Motion& next) {
  std::vector<double> sign;
  if (motion.spline && next.spline) {
    MotionSpline& s = *motion.spline;
    append_track(s.root_position, next.spline->root_position, false);
    for (size_t l = 0; l < s.rotation.size(); ++l)
      sign.push_back(append_track(s.rotation[l], next.spline->rotation[l], true));
  }
  const int last = motion.frames.empty() ? next.frames.front().frame - 1 : motion.frames.back().frame;
  for (const MotionFrame& f : next.frames) {
    if (f.frame <= last) continue;
    motion.frames.push_back(f);
    // The rotations as the joined spline evaluates them (the same rotations).
    std::vector<Eigen::Quaterniond>& q = motion.frames.back().pose.rotations;
    for (size_t l = 0; l < q.size() && l < sign.size(); ++l)
      if (sign[l] < 0) q[l].coeffs() = -q[l].coeffs();
  }
}

void append_window_report(SolveReport& report, const SolveReport& next) {
  report.seconds += next.seconds;
  report.footage_seconds += next.footage_seconds;
  report.track_seconds += next.track_seconds;
  report.retrack_seconds += next.retrack_seconds;
  report.frames += next.frames - 1;
  report.iterations += next.iterations;
  report.knots += next.knots - 1;
  report.problems.insert(report.problems.end(), next.problems.begin(), next.problems.end());
  report.track_finest_scales.insert(report.track_finest_scales.end(),
                                    next.track_finest_scales.begin(),
                                    next.track_finest_scales.end());
  report.tracks_dropped_at_keys += next.tracks_dropped_at_keys;
  report.track_targets += next.track_targets;
  report.unseen_known = report.unseen_known && next.unseen_known;
  report.unseen.insert(report.unseen.end(), next.unseen.begin(), next.unseen.end());
  report.landmark_stats.frames_used += next.landmark_stats.frames_used;
  report.landmark_stats.swapped_sides += next.landmark_stats.swapped_sides;
  report.landmark_stats.outliers += next.landmark_stats.outliers;
  report.landmark_stats.key_offsets += next.landmark_stats.key_offsets;
  report.landmark_seconds += next.landmark_seconds;
  if (!next.landmark_px.empty())
    report.landmark_px.insert(report.landmark_px.end(), next.landmark_px.begin() + 1,
                              next.landmark_px.end());
}

}  // namespace kagami
