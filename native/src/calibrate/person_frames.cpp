// The frames of a landmark pass that show an upright person, each reduced to a point between the
// feet and the shoulders' midpoint: what camera_from_person measures the camera with.
#include <Eigen/Geometry>
#include <cmath>

#include "kagami/calibrate.hpp"

namespace kagami {

namespace {

// BlazePose's landmark numbers (landmark_names()).
constexpr int kEyes[] = {2, 5}, kEars[] = {7, 8};
constexpr int kShoulders[] = {11, 12}, kHips[] = {23, 24};
constexpr int kFoot[2][3] = {{27, 29, 31}, {28, 30, 32}};  // left, right: ankle, heel, toe

// A landmark the network places in the image (its presence probability).
constexpr double kMinPresence = 0.5;
// Smallest person (px, feet to shoulders) whose landmarks still tell an upright body apart.
constexpr double kMinSize = 24;
// An upright body: the feet-to-shoulders line within this angle of the image's vertical (a camera
// rolled by more is not looked for), the hips and the head on it at a standing body's places
// (on the samples' walks: hips 0.58, eyes and ears 1.12 of the way), off it by at most this share
// of its length.
constexpr double kMaxLeanDeg = 35;
constexpr double kHipAlong[2] = {0.40, 0.78}, kHeadAlong[2] = {0.98, 1.30};
constexpr double kMaxAcross = 0.20;

Eigen::Vector2d point(const LandmarkFrame& f, int i) { return f.points[i].image.head<2>(); }

Eigen::Vector2d mean_of(const LandmarkFrame& f, std::initializer_list<int> ids) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int i : ids) sum += point(f, i);
  return sum / double(ids.size());
}

bool present(const LandmarkFrame& f, std::initializer_list<int> ids) {
  for (int i : ids) {
    if (f.points[i].presence < kMinPresence) return false;
  }
  return true;
}

bool in_image(const Eigen::Vector2d& p, int width, int height) {
  return p.x() >= -0.5 && p.y() >= -0.5 && p.x() <= width - 0.5 && p.y() <= height - 0.5;
}

// Where `p` lies along the line from `from` to `to` (0 at `from`, 1 at `to`) and off it (shares
// of its length).
void along_across(const Eigen::Vector2d& from, const Eigen::Vector2d& to, const Eigen::Vector2d& p,
                  double* along, double* across) {
  const Eigen::Vector2d axis = to - from;
  const double n2 = axis.squaredNorm();
  const Eigen::Vector2d d = p - from;
  *along = d.dot(axis) / n2;
  *across = std::abs(axis.x() * d.y() - axis.y() * d.x()) / n2;
}

bool upright(const LandmarkFrame& f, const Eigen::Vector2d& feet, const Eigen::Vector2d& top,
             const Eigen::Vector2d& head) {
  const Eigen::Vector2d axis = top - feet;
  const double lean = std::atan2(std::abs(axis.x()), -axis.y()) * 180 / M_PI;
  if (lean > kMaxLeanDeg) return false;
  double along, across;
  along_across(feet, top, mean_of(f, {kHips[0], kHips[1]}), &along, &across);
  if (along < kHipAlong[0] || along > kHipAlong[1] || across > kMaxAcross) return false;
  along_across(feet, top, head, &along, &across);
  return along >= kHeadAlong[0] && along <= kHeadAlong[1] && across <= kMaxAcross;
}

}  // namespace

PersonSelection person_frames(const Landmarks& landmarks, int width, int height, int frame_begin,
                              int frame_end, double min_score) {
  PersonSelection s;
  for (const LandmarkFrame& f : landmarks.frames) {
    if (f.frame < frame_begin || f.frame > frame_end) continue;
    ++s.total;
    if (f.points.size() != static_cast<size_t>(kLandmarkCount) || f.score < min_score) {
      ++s.no_person;
      continue;
    }
    const Eigen::Vector2d foot[2] = {mean_of(f, {kFoot[0][0], kFoot[0][1], kFoot[0][2]}),
                                     mean_of(f, {kFoot[1][0], kFoot[1][1], kFoot[1][2]})};
    const Eigen::Vector2d feet = 0.5 * (foot[0] + foot[1]);
    const Eigen::Vector2d top = mean_of(f, {kShoulders[0], kShoulders[1]});
    const Eigen::Vector2d head = mean_of(f, {kEyes[0], kEyes[1], kEars[0], kEars[1]});
    const bool visible =
        present(f, {kEyes[0], kEyes[1], kEars[0], kEars[1], kShoulders[0], kShoulders[1]}) &&
        present(f,
                {kFoot[0][0], kFoot[0][1], kFoot[0][2], kFoot[1][0], kFoot[1][1], kFoot[1][2]}) &&
        in_image(head, width, height) && in_image(foot[0], width, height) &&
        in_image(foot[1], width, height);
    const double size = (top - feet).norm();
    if (!visible || size < kMinSize) {
      ++s.cut_off;
      continue;
    }
    if (!upright(f, feet, top, head)) {
      ++s.not_upright;
      continue;
    }
    PersonFrame p;
    p.frame = f.frame;
    p.feet = feet;
    p.shoulders = top;
    p.size = size;
    s.frames.push_back(p);
  }
  return s;
}

}  // namespace kagami
