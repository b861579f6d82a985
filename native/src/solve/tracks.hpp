// Point tracks and frame-to-frame flow from the footage (tracks > 0 or flow > 0): dense optical
// flow (OpenCV DIS) between consecutive frames, both ways, around the person; every model point
// visible at a keyframe (whose pose is the artist's, exact) is followed frame by frame towards the
// neighbouring keys while the forward and backward flows agree.
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "kagami/camera.hpp"
#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "solve/model.hpp"
#include "solve/progress.hpp"
#include "solve/spline_blocks.hpp"

namespace kagami {

struct TrackTarget {
  float u = 0, v = 0, steps = -1;  // steps < 0: none
};

// Flow of pair (i, i + 1) (flow > 0): forward and backward, quarter size, in track-level pixels,
// over the box rect (track-level pixels).
struct PairFlow {
  cv::Rect rect;
  cv::Mat forward, backward;
  // The displacement at track-level pixel p when the two flows agree within `tolerance`.
  bool at(const Eigen::Vector2d& p, double tolerance, Eigen::Vector2d* d) const;
};

struct PointTracks {
  Camera camera;  // of the flow's pyramid level
  // [frame][point][slot]: up to two targets per point (slot 0: from the key before, slot 1: from
  // the key after), in pixels of `camera`.
  std::vector<std::vector<std::array<TrackTarget, 2>>> targets;
  std::vector<PairFlow> pair_flows;  // per frame pair (flow > 0)
  std::vector<int> finest_scales;    // DIS's finest scale per stretch between stops
  int dropped_at_keys = 0;           // by track_key_check
  // How many (frame, point, direction) targets the tracks give the solve.
  long target_count() const;
};

// The tracks (and pair flows) of the whole range. `predicted` (a motion's kinematics per frame)
// starts each pair's flow from the flow that motion predicts; without it and with retrack the
// tracks are made at half size at least. `spline` poses the keys.
void compute_tracks(const SolveModel& m, const Footage& footage, const Spline& spline,
                    const Progress& progress, const std::vector<Kinematics>* predicted,
                    PointTracks& out);

// A pixel of camera `from` in camera `to`, two pyramid levels of the same camera.
Eigen::Vector2d pixel_in(const Camera& from, const Camera& to, double u, double v);
// Bilinear sample of a CV_32FC2 flow at (u, v), clamped to its edges.
Eigen::Vector2d flow_at(const cv::Mat& flow, double u, double v);
// The box (x0, y0, x1, y1) of a pose's joints and tips in `camera`'s image, grown from `box`; empty
// (x1 < x0) when none is in front of the camera.
std::array<double, 4> image_box(const Model& body, const Kinematics& kin, const Camera& camera,
                                std::array<double, 4> box = {1e9, 1e9, -1e9, -1e9});

}  // namespace kagami
