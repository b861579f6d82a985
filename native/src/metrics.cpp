// MPJPE, 2-D error and jitter of a motion against the truth (DESIGN.md "How results are measured").
#include "kagami/metrics.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "kagami/pose.hpp"

namespace kagami {

Score score_motion(const Model& model, const Camera& camera, const std::set<int>& keyframes,
                   const Motion& truth, const Motion& solved) {
  const size_t n = model.links.size();
  Score score;
  score.links.resize(n);
  std::vector<int> count_2d(n, 0);
  for (size_t i = 0; i < n; ++i) score.links[i].name = model.links[i].name;
  const Eigen::Vector3d view_axis = camera.world_to_camera.block<1, 3>(2, 0).transpose();

  for (const MotionFrame& t : truth.frames) {
    if (keyframes.count(t.frame)) continue;
    const MotionFrame* s = solved.find(t.frame);
    if (!s) continue;
    if (t.joints.size() != n || s->joints.size() != n) {
      throw ScoreError("frame " + std::to_string(t.frame) + ": joints do not match the body");
    }
    ++score.frames;
    const MotionFrame* tp = truth.find(t.frame - 1);
    const MotionFrame* tn = truth.find(t.frame + 1);
    const MotionFrame* sp = solved.find(t.frame - 1);
    const MotionFrame* sn = solved.find(t.frame + 1);
    const bool has_jitter = tp && tn && sp && sn;
    if (has_jitter) ++score.jitter_frames;
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) offset += s->joints[i] - t.joints[i];
    offset /= static_cast<double>(n);
    score.offset_mm += 1000.0 * offset.norm();
    score.offset_depth_mm += 1000.0 * std::abs(view_axis.dot(offset));
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d error = s->joints[i] - t.joints[i];
      score.pose_mm += 1000.0 * (error - offset).norm();
      score.links[i].mpjpe_mm += 1000.0 * error.norm();
      score.links[i].depth_mm += 1000.0 * std::abs(view_axis.dot(error));
      double us, vs, ut, vt;
      if (camera.project<double>(s->joints[i], &us, &vs) &&
          camera.project<double>(t.joints[i], &ut, &vt)) {
        score.links[i].error_2d_px += std::hypot(us - ut, vs - vt);
        ++count_2d[i];
      }
      if (has_jitter) {
        const Eigen::Vector3d as = sn->joints[i] - 2.0 * s->joints[i] + sp->joints[i];
        const Eigen::Vector3d at = tn->joints[i] - 2.0 * t.joints[i] + tp->joints[i];
        score.links[i].jitter_mm += 1000.0 * (as - at).norm();
      }
    }
  }
  if (score.frames == 0) {
    throw ScoreError("no frame to score: the motion and the truth share no non-keyframe frame");
  }
  int total_2d = 0;
  for (size_t i = 0; i < n; ++i) {
    LinkScore& l = score.links[i];
    score.mpjpe_mm += l.mpjpe_mm;
    score.depth_mm += l.depth_mm;
    score.error_2d_px += l.error_2d_px;
    score.jitter_mm += l.jitter_mm;
    total_2d += count_2d[i];
    l.mpjpe_mm /= score.frames;
    l.depth_mm /= score.frames;
    l.error_2d_px = count_2d[i] ? l.error_2d_px / count_2d[i] : std::nan("");
    l.jitter_mm = score.jitter_frames ? l.jitter_mm / score.jitter_frames : std::nan("");
  }
  score.mpjpe_mm /= double(score.frames) * n;
  score.pose_mm /= double(score.frames) * n;
  score.offset_mm /= score.frames;
  score.offset_depth_mm /= score.frames;
  score.depth_mm /= double(score.frames) * n;
  score.error_2d_px = total_2d ? score.error_2d_px / total_2d : std::nan("");
  score.jitter_mm =
      score.jitter_frames ? score.jitter_mm / (double(score.jitter_frames) * n) : std::nan("");
  return score;
}

nlohmann::json score_to_json(const Score& score) {
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); };
  nlohmann::json links = nlohmann::json::object();
  for (const auto& l : score.links) {
    links[l.name] = {{"mpjpe_mm", num(l.mpjpe_mm)},
                     {"error_2d_px", num(l.error_2d_px)},
                     {"jitter_mm", num(l.jitter_mm)},
                     {"depth_mm", num(l.depth_mm)}};
  }
  return {{"mpjpe_mm", num(score.mpjpe_mm)},      {"error_2d_px", num(score.error_2d_px)},
          {"jitter_mm", num(score.jitter_mm)},    {"depth_mm", num(score.depth_mm)},
          {"offset_mm", num(score.offset_mm)},    {"offset_depth_mm", num(score.offset_depth_mm)},
          {"pose_mm", num(score.pose_mm)},        {"frames", score.frames},
          {"jitter_frames", score.jitter_frames}, {"links", links}};
}

std::string score_table(const Score& score) {
  std::ostringstream out;
  char line[200];
  std::snprintf(line, sizeof line, "%-14s %10s %10s %12s %10s\n", "link", "MPJPE mm", "2-D px",
                "jitter mm/f2", "depth mm");
  out << line;
  for (const auto& l : score.links) {
    std::snprintf(line, sizeof line, "%-14s %10.1f %10.2f %12.2f %10.1f\n", l.name.c_str(),
                  l.mpjpe_mm, l.error_2d_px, l.jitter_mm, l.depth_mm);
    out << line;
  }
  std::snprintf(line, sizeof line, "%-14s %10.1f %10.2f %12.2f %10.1f\n", "all", score.mpjpe_mm,
                score.error_2d_px, score.jitter_mm, score.depth_mm);
  out << line;
  std::snprintf(line, sizeof line,
                "whole body: offset %.1f mm (%.1f along the viewing axis); pose, the offset "
                "taken off: %.1f mm\n",
                score.offset_mm, score.offset_depth_mm, score.pose_mm);
  out << line;
  std::snprintf(line, sizeof line, "(%d non-keyframe frames scored, jitter on %d)\n", score.frames,
                score.jitter_frames);
  out << line;
  return out.str();
}

nlohmann::json shot_keyed_from_truth(const Shot& shot, const Motion& truth, int every) {
  nlohmann::json doc = shot_to_json(shot);
  nlohmann::json keys = nlohmann::json::array();
  for (int f = shot.frame_begin; f <= shot.frame_end; ++f) {
    if ((f - shot.frame_begin) % every != 0 && f != shot.frame_end) continue;
    const MotionFrame* t = truth.find(f);
    if (!t) throw ScoreError("truth has no frame " + std::to_string(f));
    nlohmann::json key = pose_to_json(shot.body, t->pose);
    key["frame"] = f;
    keys.push_back(key);
  }
  doc["keyframes"] = keys;
  return doc;
}

}  // namespace kagami
