// Point tracks from dense optical flow: the flows segment by segment, then the tracks from the
// keys, checked against the next key.
#include "solve/tracks.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <thread>

#include "solve/photometric.hpp"

namespace kagami {

namespace {

// The frames' grey images at the flow's level (one stretch's at a time: grey_stretch) and, for
// frame pair (i, i + 1), the box the flow is computed in: the keyframe spline's joints and tips at
// both frames, widened by a third of the box's size + 16 px (the spline can be that far off
// between keys).
struct FlowInput {
  std::vector<cv::Mat> grey;  // [frame index]: empty outside the stretch being tracked
  std::vector<cv::Rect> rect;
  std::vector<double> person_height;  // of the spline's joints and tips, pixels
};

// The grey images of frame indices [a, b] at the flow's level, the others released (the one at a
// is kept from the stretch before). Blurred first (track_blur): rendered and real footage is
// grainy, and on low-contrast parts (a bare foot on tiles) the noise alone breaks the
// forward-backward check within a frame.
void grey_stretch(const SolveModel& m, FootageReader& footage, int level, int a, int b,
                  FlowInput& in) {
  for (int i = 0; i < static_cast<int>(in.grey.size()); ++i)
    if (i < a || i > b) in.grey[i].release();
  std::vector<int> frames;
  for (int i = a; i <= b; ++i)
    if (in.grey[i].empty()) frames.push_back(m.begin + i);
  footage.each(frames, [&](int f, const FootageImage& image) {
    cv::Mat& grey = in.grey[f - m.begin];
    Footage::grey_at(image, level).convertTo(grey, CV_8U, 255.0);
    if (m.settings.track_blur > 0)
      cv::GaussianBlur(grey, grey, cv::Size(0, 0), m.settings.track_blur);
  });
}

FlowInput flow_input(const SolveModel& m, const Footage& footage, int level, const Camera& camera) {
  const int n = m.frames();
  FlowInput in;
  in.grey.resize(n);
  in.rect.resize(n);
  in.person_height.assign(n, 0.0);
  const cv::Size size = footage.level_size(level);
  const int W = size.width, H = size.height;
  for (int i = 0; i + 1 < n; ++i) {
    const auto [x0, y0, x1, y1] = image_box(m.body, m.initial_kin[i + 1], camera,
                                            image_box(m.body, m.initial_kin[i], camera));
    if (x1 < x0) continue;
    in.person_height[i] = y1 - y0;
    const double e = std::max(x1 - x0, y1 - y0) / 3 + 16;
    const int ax = std::clamp(static_cast<int>(x0 - e), 0, W - 1);
    const int ay = std::clamp(static_cast<int>(y0 - e), 0, H - 1);
    const int bx = std::clamp(static_cast<int>(x1 + e) + 1, ax + 1, W);
    const int by = std::clamp(static_cast<int>(y1 + e) + 1, ay + 1, H);
    in.rect[i] = cv::Rect(ax, ay, bx - ax, by - ay);
  }
  return in;
}

// The optical flow a motion predicts from pose `from` to pose `to` inside `box` (pixels of
// `camera`): a body pixel moves with the front-most link there, the background stays (the camera
// does not move).
cv::Mat predicted_flow(const Model& body, const Camera& camera, const Kinematics& from,
                       const Kinematics& to, const cv::Rect& box) {
  LinkIdBuffer ids;
  render_link_ids(body, camera, from, ids);
  cv::Mat flow(box.size(), CV_32FC2, cv::Scalar(0, 0));
  const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d tc = camera.world_to_camera.topRightCorner<3, 1>();
  for (int y = 0; y < box.height; ++y) {
    cv::Vec2f* row = flow.ptr<cv::Vec2f>(y);
    for (int x = 0; x < box.width; ++x) {
      const int u = box.x + x, v = box.y + y;
      const int l = ids.at(u, v);
      if (l < 0) continue;
      const double z = ids.depth[static_cast<size_t>(v) * ids.width + u];
      const Eigen::Vector3d xc((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z);
      const Eigen::Vector3d xw = Rc.transpose() * (xc - tc);
      const Eigen::Vector3d moved =
          to.joint[l] + to.rotation[l] * (from.rotation[l].transpose() * (xw - from.joint[l]));
      double pu, pv, pz;
      if (!camera.project(moved, &pu, &pv, &pz)) continue;
      row[x] = cv::Vec2f(static_cast<float>(pu - u), static_cast<float>(pv - v));
    }
  }
  return flow;
}

// One stretch's flows, frame pairs [a, b): forward[i] (i -> i + 1) or backward[i + 1] (i + 1 -> i),
// for one thread.
struct StretchFlows {
  const SolveModel& m;
  const Progress& progress;
  const FlowInput& in;
  const Camera& camera;
  const std::vector<Kinematics>* predicted;
  int finest = 1;
  std::vector<cv::Mat> forward, backward;
  std::atomic<bool> stopped{false};
  int pairs_done = 0;

  void run(int a, int b, bool fwd);
};

void StretchFlows::run(int a, int b, bool fwd) {
  const int n = m.frames();
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  // Sparser patches and fewer descent steps than the preset: as accurate on the samples' tracks, a
  // third faster.
  dis->setPatchStride(4);
  dis->setGradientDescentIterations(12);
  dis->setFinestScale(finest);
  // Less smoothing than OpenCV's 20 keeps a thin limb's flow apart from what is behind it.
  dis->setVariationalRefinementAlpha(static_cast<float>(m.settings.track_smoothness));
  for (int i = a; i < b && !stopped.load(); ++i) {
    if (progress.cancelled()) stopped = true;
    // Progress from the calling thread only, and without check_cancel's throw (the other thread
    // must be joined first).
    if (fwd && progress.reporting()) {
      SolveProgress p;
      p.stage = "tracks";
      const double done = double(pairs_done++) / std::max(1, n - 1);
      p.fraction = predicted ? progress.solve_fraction(progress.done_units +
                                                       done * (m.settings.joint_iterations + 1))
                             : 0.1 + (progress.solve_start() - 0.1) * done;
      progress.report(p);
    }
    const cv::Rect& r = in.rect[i];
    if (r.width < 16 || r.height < 16) continue;
    // DIS wants continuous images: copy the boxes.
    const cv::Mat ia = in.grey[i](r).clone(), ib = in.grey[i + 1](r).clone();
    cv::Mat& out = fwd ? forward[i] : backward[i + 1];
    try {
      // A predicted flow of the box's size starts DIS's search (OpenCV uses a flow passed in as the
      // initial approximation).
      if (predicted) {
        out = fwd ? predicted_flow(m.body, camera, (*predicted)[i], (*predicted)[i + 1], r)
                  : predicted_flow(m.body, camera, (*predicted)[i + 1], (*predicted)[i], r);
      }
      if (fwd) {
        dis->calc(ia, ib, out);
      } else {
        dis->calc(ib, ia, out);
      }
    } catch (const cv::Exception&) {
      out = cv::Mat();  // no flow: tracks stop here
    }
  }
}

// Follows every model point visible at keyframe `key` frame by frame towards `stop` (one step past
// it is never taken) while the forward and backward flows agree.
void follow_tracks(const SolveModel& m, const Spline& spline, int key, int stop,
                   const std::vector<cv::Rect>& rect, const std::vector<cv::Mat>& forward,
                   const std::vector<cv::Mat>& backward, PointTracks& out) {
  const SolverSettings& s = m.settings;
  const Camera& camera = out.camera;
  const int dir = stop > key ? 1 : -1;
  const double w = camera.width, h = camera.height;
  Kinematics kin;
  forward_kinematics(m.body, spline.pose(m.body, key), kin);
  LinkIdBuffer ids;
  render_link_ids(m.body, camera, kin, ids);
  for (int d = 0; d < m.body.size(); ++d) {
    for (int i = 0; i < static_cast<int>(m.points[d].size()); ++i) {
      double u0, v0;
      if (!point_visible(m.body, camera, kin, ids, d, m.points[d][i], s.min_facing, 2.0, &u0, &v0))
        continue;
      Eigen::Vector2d p(u0, v0);
      for (int f = key; f != stop; f += dir) {
        const int fi = f - m.begin;
        const cv::Rect& r = rect[dir > 0 ? fi : fi - 1];
        const cv::Mat& there = dir > 0 ? forward[fi] : backward[fi];
        const cv::Mat& back_flow = dir > 0 ? backward[fi + 1] : forward[fi - 1];
        if (there.empty() || back_flow.empty()) break;
        const Eigen::Vector2d o(r.x, r.y);
        auto inside = [&](const Eigen::Vector2d& x) {
          return x.x() >= r.x && x.y() >= r.y && x.x() <= r.x + r.width - 1 &&
                 x.y() <= r.y + r.height - 1 && x.x() <= w - 1 && x.y() <= h - 1;
        };
        if (!inside(p)) break;
        const Eigen::Vector2d q = p + flow_at(there, p.x() - o.x(), p.y() - o.y());
        if (!inside(q)) break;
        const Eigen::Vector2d back = q + flow_at(back_flow, q.x() - o.x(), q.y() - o.y());
        // A fast step may be off by more than a slow one (DIS's error grows with the displacement,
        // and a plain limb's flow is set by its edges): the tolerance grows with the step. A track
        // that still strays is dropped at the next key (track_key_check).
        if ((back - p).norm() >
            std::max(s.track_consistency, s.track_consistency_relative * (q - p).norm()))
          break;
        p = q;
        TrackTarget& t = out.targets[fi + dir][m.point_offset[d] + i][dir > 0 ? 0 : 1];
        t.u = static_cast<float>(p.x());
        t.v = static_cast<float>(p.y());
        t.steps = static_cast<float>(std::abs(f + dir - key));
      }
    }
  }
}

// The tracks from keyframe `key` that reach keyframe `stop` are checked against the artist's pose
// there: a track that lands farther than track_key_check times the person's height from its point's
// pixel followed something else on the way (most often an occluder that covered the point at the
// key or passed over it, its edge carrying the track along) and is dropped, every step of it.
// Whether the pose hides the point there is not asked: on a small body the z-buffer gives many
// points near a joint to the next link. Returns how many were dropped.
int check_tracks_at_key(const SolveModel& m, int key, int stop, PointTracks& out) {
  const Kinematics& kin = m.initial_kin[stop - m.begin];  // the keyframe's pose: the artist's
  const std::array<double, 4> box = image_box(m.body, kin, out.camera);
  const double reach = m.settings.track_key_check * std::max(0.0, box[3] - box[1]);
  const int steps = std::abs(stop - key), dir = stop > key ? 1 : -1, slot = dir > 0 ? 0 : 1;
  int dropped = 0;
  for (int d = 0; d < m.body.size(); ++d) {
    for (int i = 0; i < static_cast<int>(m.points[d].size()); ++i) {
      const int pi = m.point_offset[d] + i;
      const TrackTarget& end = out.targets[stop - m.begin][pi][slot];
      if (end.steps != steps) continue;  // ended before the key
      double u, v, z;
      const Eigen::Vector3d x = kin.joint[d] + kin.rotation[d] * m.points[d][i].rest;
      if (out.camera.project(x, &u, &v, &z) && std::hypot(end.u - u, end.v - v) <= reach) continue;
      ++dropped;
      for (int f = key + dir; f != stop + dir; f += dir)
        out.targets[f - m.begin][pi][slot].steps = -1;
    }
  }
  return dropped;
}

// DIS's finest scale for the stretch of pairs [a, b): track_finest_scale, or for "auto" 0 where the
// person is short in the image (far away, or small footage): at half size a limb there is narrower
// than DIS's 8-pixel patches, and the search that small costs no more than a near person's at half
// size.
int finest_scale(const SolverSettings& s, const FlowInput& in, int a, int b) {
  if (s.track_finest_scale >= 0) return s.track_finest_scale;
  const double tallest =
      *std::max_element(in.person_height.begin() + a, in.person_height.begin() + b);
  return tallest < s.track_auto_height ? 0 : 1;
}

// The tracks of one stretch between stops, from the keys at its ends.
void stretch_tracks(const SolveModel& m, const Spline& spline, int from, int to,
                    const FlowInput& in, const StretchFlows& flows, PointTracks& out) {
  const SolverSettings& s = m.settings;
  const bool from_start = m.is_key(from), from_end = m.is_key(to);
  if (s.tracks <= 0) return;
  if (from_start) follow_tracks(m, spline, from, to, in.rect, flows.forward, flows.backward, out);
  if (from_end) follow_tracks(m, spline, to, from, in.rect, flows.forward, flows.backward, out);
  if (from_start && from_end && s.track_key_check > 0) {
    out.dropped_at_keys += check_tracks_at_key(m, from, to, out);
    out.dropped_at_keys += check_tracks_at_key(m, to, from, out);
  }
}

}  // namespace

bool PairFlow::at(const Eigen::Vector2d& p, double tolerance, Eigen::Vector2d* d) const {
  if (forward.empty()) return false;
  auto sample = [&](const cv::Mat& m, const Eigen::Vector2d& x, Eigen::Vector2d* out) {
    const double u = (x.x() - rect.x - 1.5) / 4, v = (x.y() - rect.y - 1.5) / 4;
    if (u < 0 || v < 0 || u > m.cols - 1 || v > m.rows - 1) return false;
    *out = flow_at(m, u, v);
    return true;
  };
  Eigen::Vector2d f, b;
  if (!sample(forward, p, &f) || !sample(backward, p + f, &b)) return false;
  if ((f + b).norm() > tolerance) return false;
  *d = f;
  return true;
}

long PointTracks::target_count() const {
  long n = 0;
  for (const auto& frame : targets)
    for (const auto& point : frame)
      for (const TrackTarget& t : point) n += t.steps > 0;
  return n;
}

void compute_tracks(const SolveModel& m, const Footage& footage, const Spline& spline,
                    const Progress& progress, const std::vector<Kinematics>* predicted,
                    PointTracks& out) {
  const SolverSettings& s = m.settings;
  // With retrack the first tracks (for the level pass) are made at half size, if the flow's level
  // is the full one: the second pass makes the full-size ones.
  const int wanted = m.retracking() && !predicted ? std::max(m.track_level(), 1) : m.track_level();
  const int level = std::min<int>(wanted, footage.max_level);
  out.camera = pyramid_camera(m.shot.camera, level);
  const int n = m.frames();
  FlowInput in = flow_input(m, footage, level, out.camera);
  FootageReader reader(footage);  // the stretches' images, decoded once each in order
  out.targets.assign(n, std::vector<std::array<TrackTarget, 2>>(m.point_count()));
  // Segment by segment between the keys (and the ends of the range), so that only one segment's
  // flows are held at a time: its forward and backward flows in two threads (DIS itself is mostly
  // serial), then the tracks from the key at its start (forwards) and from the key at its end
  // (backwards).
  std::vector<int> stops = {m.begin, m.end};
  stops.insert(stops.end(), m.key_frames.begin(), m.key_frames.end());
  std::sort(stops.begin(), stops.end());
  stops.erase(std::unique(stops.begin(), stops.end()), stops.end());
  StretchFlows flows{
      m, progress, in, out.camera, predicted, 1, std::vector<cv::Mat>(n), std::vector<cv::Mat>(n)};
  out.pair_flows.assign(s.flow > 0 ? n : 0, PairFlow());
  out.finest_scales.clear();
  out.dropped_at_keys = 0;
  for (size_t si = 0; si + 1 < stops.size(); ++si) {
    const int a = stops[si] - m.begin, b = stops[si + 1] - m.begin;
    grey_stretch(m, reader, level, a, b, in);
    flows.finest = finest_scale(s, in, a, b);
    out.finest_scales.push_back(flows.finest);
    std::thread other([&] { flows.run(a, b, false); });
    flows.run(a, b, true);
    other.join();
    progress.check_cancel();
    stretch_tracks(m, spline, stops[si], stops[si + 1], in, flows, out);
    if (s.flow > 0) {
      // Kept for the frame-to-frame flow term, a quarter of the size each way.
      for (int i = a; i < b; ++i) {
        PairFlow& pf = out.pair_flows[i];
        pf.rect = in.rect[i];
        if (flows.forward[i].empty() || flows.backward[i + 1].empty()) continue;
        cv::resize(flows.forward[i], pf.forward, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
        cv::resize(flows.backward[i + 1], pf.backward, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
      }
    }
    for (int i = a; i <= b; ++i) {
      if (i < b) flows.forward[i].release();
      if (i > a) flows.backward[i].release();
    }
  }
}

Eigen::Vector2d pixel_in(const Camera& from, const Camera& to, double u, double v) {
  return Eigen::Vector2d((u - from.cx) / from.fx * to.fx + to.cx,
                         (v - from.cy) / from.fy * to.fy + to.cy);
}

Eigen::Vector2d flow_at(const cv::Mat& flow, double u, double v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const double ax = u - x0, ay = v - y0;
  Eigen::Vector2d out(0, 0);
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const int x = std::clamp(x0 + dx, 0, flow.cols - 1),
                y = std::clamp(y0 + dy, 0, flow.rows - 1);
      const double w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      const cv::Vec2f& f = flow.at<cv::Vec2f>(y, x);
      out += w * Eigen::Vector2d(f[0], f[1]);
    }
  }
  return out;
}

std::array<double, 4> image_box(const Model& body, const Kinematics& kin, const Camera& camera,
                                std::array<double, 4> box) {
  for (int l = 0; l < body.size(); ++l) {
    for (const Eigen::Vector3d& x : {kin.joint[l], kin.tip[l]}) {
      double u, v, z;
      if (!camera.project(x, &u, &v, &z) || z < 1e-3) continue;
      box = {std::min(box[0], u), std::min(box[1], v), std::max(box[2], u), std::max(box[3], v)};
    }
  }
  return box;
}

}  // namespace kagami
