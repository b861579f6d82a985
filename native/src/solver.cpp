// The motion solver: spline control points against torques and brightness constancy, level by
// level (paper §4.4 eq. 16), with Kagami's additions (free knots, keyframe anchors, subtree
// points, sweeps, coarse-to-fine) switched by SolverSettings.
#include "kagami/solver.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <set>
#include <stdexcept>
#include <thread>

#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "solve/chain.hpp"
#include "solve/costs.hpp"
#include "solve/photometric.hpp"
#include "solve/torque.hpp"
#include "solve/unseen.hpp"

namespace kagami {

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// One track of the solver's spline, its control points as Ceres parameter blocks: per knot a
// value block and tangent blocks (one shared block when the tangents are tied, i.e. C1).
struct Track {
  int dim = 0;
  bool tied = true;
  std::vector<std::vector<double>> value, tin, tout;
  double* in(int k) { return tied ? tout[k].data() : tin[k].data(); }
  const double* in(int k) const { return tied ? tout[k].data() : tin[k].data(); }
  double* out(int k) { return tout[k].data(); }
  const double* out(int k) const { return tout[k].data(); }
};

struct Spline {
  std::vector<int> knots;
  std::vector<char> is_key;
  Track position;
  std::vector<Track> rotation;

  int knot_count() const { return static_cast<int>(knots.size()); }
  // Segment [knots[k], knots[k+1]] holding frame (the one starting at it when on a knot).
  int segment(int frame) const {
    const auto it = std::upper_bound(knots.begin(), knots.end(), frame);
    int k = static_cast<int>(it - knots.begin()) - 1;
    return std::clamp(k, 0, knot_count() - 2);
  }
  void evaluate(const Track& t, int frame, double* out) const {
    const int k = segment(frame);
    hermite_segment<double>(knots[k], knots[k + 1], t.value[k].data(), t.out(k),
                            t.value[k + 1].data(), t.in(k + 1), t.dim, frame, out);
  }
  Pose pose(const Model& model, int frame) const {
    Pose pose;
    double x[4];
    evaluate(position, frame, x);
    pose.root_position = Eigen::Vector3d(x[0], x[1], x[2]);
    pose.rotations.resize(model.size());
    for (int l = 0; l < model.size(); ++l) {
      evaluate(rotation[l], frame, x);
      const Link& link = model.links[l];
      Eigen::Quaterniond q(x[0], x[1], x[2], x[3]);
      if (link.joint == JointType::Hinge) {
        const double s = x[1] * link.axis(0) + x[2] * link.axis(1) + x[3] * link.axis(2);
        q = Eigen::Quaterniond(x[0], s * link.axis(0), s * link.axis(1), s * link.axis(2));
      }
      const double n = q.norm();
      pose.rotations[l] =
          n > 1e-12 ? Eigen::Quaterniond(q.coeffs() / n) : Eigen::Quaterniond::Identity();
    }
    return pose;
  }
  HermiteTrack hermite(const Track& t) const {
    HermiteTrack h;
    const int K = knot_count();
    h.knots.assign(knots.begin(), knots.end());
    h.value.resize(K, t.dim);
    h.tangent_in.resize(K, t.dim);
    h.tangent_out.resize(K, t.dim);
    for (int k = 0; k < K; ++k) {
      for (int d = 0; d < t.dim; ++d) {
        h.value(k, d) = t.value[k][d];
        h.tangent_in(k, d) = t.in(k)[d];
        h.tangent_out(k, d) = t.out(k)[d];
      }
    }
    return h;
  }
  MotionSpline motion_spline() const {
    MotionSpline s;
    s.root_position = hermite(position);
    for (const Track& t : rotation) s.rotation.push_back(hermite(t));
    return s;
  }
};

// Knots: the keyframes, the ends of the range, and (knot_spacing > 0) free knots between.
std::vector<int> solver_knots(const Shot& shot, int spacing, std::vector<char>* is_key) {
  std::set<int> keys;
  for (const Keyframe& k : shot.keyframes) keys.insert(k.frame);
  std::vector<int> anchors(keys.begin(), keys.end());
  if (anchors.front() > shot.frame_begin) anchors.insert(anchors.begin(), shot.frame_begin);
  if (anchors.back() < shot.frame_end) anchors.push_back(shot.frame_end);
  std::vector<int> knots;
  for (size_t i = 0; i + 1 < anchors.size(); ++i) {
    knots.push_back(anchors[i]);
    const int gap = anchors[i + 1] - anchors[i];
    if (spacing > 0) {
      const int pieces = std::max(1, static_cast<int>(std::lround(double(gap) / spacing)));
      for (int p = 1; p < pieces; ++p) {
        const int f = anchors[i] + static_cast<int>(std::lround(double(gap) * p / pieces));
        if (f > knots.back() && f < anchors[i + 1]) knots.push_back(f);
      }
    }
  }
  knots.push_back(anchors.back());
  is_key->assign(knots.size(), 0);
  for (size_t i = 0; i < knots.size(); ++i) (*is_key)[i] = keys.count(knots[i]) ? 1 : 0;
  return knots;
}

Track track_from(const HermiteTrack& h, const std::vector<int>& knots,
                 const std::vector<char>& is_key, bool tied) {
  Track t;
  t.dim = h.dim();
  t.tied = tied;
  const int K = static_cast<int>(knots.size());
  t.value.assign(K, std::vector<double>(t.dim));
  t.tin.assign(K, std::vector<double>(t.dim));
  t.tout.assign(K, std::vector<double>(t.dim));
  for (int k = 0; k < K; ++k) {
    const auto it = std::find(h.knots.begin(), h.knots.end(), double(knots[k]));
    if (is_key[k] && it != h.knots.end()) {
      const int j = static_cast<int>(it - h.knots.begin());
      for (int d = 0; d < t.dim; ++d) {
        t.value[k][d] = h.value(j, d);
        t.tin[k][d] = h.tangent_in(j, d);
        t.tout[k][d] = h.tangent_out(j, d);
        if (tied) t.tout[k][d] = 0.5 * (h.tangent_in(j, d) + h.tangent_out(j, d));
      }
    } else {
      std::vector<double> d1(t.dim);
      h.evaluate(knots[k], t.value[k].data(), d1.data());
      t.tin[k] = d1;
      t.tout[k] = d1;
    }
  }
  return t;
}

// Per frame: the pose, its kinematics and the link-id z-buffer at the fitted pyramid level.
struct FrameView {
  Pose pose;
  Kinematics kin;
  LinkIdBuffer ids;
};

class LevelCallback : public ceres::IterationCallback {
 public:
  explicit LevelCallback(std::function<bool(const ceres::IterationSummary&)> f)
      : f_(std::move(f)) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    return f_(s) ? ceres::SOLVER_CONTINUE : ceres::SOLVER_ABORT;
  }

 private:
  std::function<bool(const ceres::IterationSummary&)> f_;
};

class MotionSolver {
 public:
  MotionSolver(const Shot& shot, const SolverSettings& settings, const SolveOptions& options)
      : shot_(shot), model_(shot.body), s_(settings), opt_(options) {
    begin_ = shot.frame_begin;
    end_ = shot.frame_end;
    for (const Keyframe& k : shot.keyframes) key_frames_.push_back(k.frame);
  }

  Motion run() {
    const Clock::time_point start = Clock::now();
    const MotionSpline initial = make_keyframe_spline(model_, shot_.keyframes, s_.tangents);
    if (opt_.interpolate_only) {
      Motion m = motion_from_keyframe_spline(initial);
      m.report = {{"seconds", seconds_since(start)},
                  {"interpolate_only", true},
                  {"tangents", settings_to_json(s_)["tangents"]}};
      return m;
    }
    build_spline(initial);
    initial_kin_.resize(end_ - begin_ + 1);
    for (int f = begin_; f <= end_; ++f) {
      forward_kinematics(model_, spline_.pose(model_, f), initial_kin_[f - begin_]);
    }
    points_ = link_surface_points(model_, s_.points_per_link);
    point_offset_.assign(model_.size() + 1, 0);
    for (int l = 0; l < model_.size(); ++l)
      point_offset_[l + 1] = point_offset_[l] + static_cast<int>(points_[l].size());
    for (int l = 0; l < model_.size(); ++l) torque_scales_.push_back(torque_scale(model_, l));
    build_torque_models();
    levels_.assign(model_.max_level() + 1, {});
    for (int l = 0; l < model_.size(); ++l) {
      if (model_.links[l].joint != JointType::Fixed) levels_[model_.links[l].level].push_back(l);
    }

    // Pyramid levels, none coarser than min_pyramid_width.
    pyramid_.clear();
    for (int level : s_.pyramid) {
      while (level > 0 && (shot_.camera.width >> level) < s_.min_pyramid_width) --level;
      if (pyramid_.empty() || pyramid_.back() != level) pyramid_.push_back(level);
    }
    // Footage.
    const int max_pyramid =
        std::max({pyramid_.front(), uses_flow() ? track_level() : 0, retracking() ? 1 : 0});
    report_progress("footage", -1, -1, -1, -1, 0, 0);
    const Clock::time_point t_footage = Clock::now();
    footage_ = read_footage(
        shot_.footage_path, shot_.first_frame, begin_, end_, max_pyramid, opt_.cancel,
        [&](double f) { report_progress("footage", -1, -1, -1, -1, 0, 0.1 * f); }, colour_level());
    const double footage_seconds = seconds_since(t_footage);
    const Clock::time_point t_tracks = Clock::now();
    if (uses_flow()) compute_tracks();
    const double track_seconds = seconds_since(t_tracks);

    total_units_ = 0;
    if (level_pass()) {
      int solved_levels = 0;
      for (const auto& level : levels_) solved_levels += !level.empty();
      total_units_ +=
          static_cast<int>(pyramid_.size()) * s_.sweeps * solved_levels * (s_.max_iterations + 1);
    }
    if (s_.joint_iterations > 0) total_units_ += s_.joint_iterations + 1;
    // With retrack, its second tracking pass counts as much as the joint refinement, and
    // without a level-by-level pass so does the first joint refinement it starts from.
    if (retracking()) total_units_ += (level_pass() ? 1 : 2) * (s_.joint_iterations + 1);
    double retrack_seconds = 0;
    json level_reports = json::array();
    int iterations = 0;
    if (level_pass()) {
      for (int pyramid : pyramid_) {
        prepare_images(pyramid);
        for (int sweep = 0; sweep < s_.sweeps; ++sweep) {
          for (int r = 0; r < static_cast<int>(levels_.size()); ++r) {
            if (levels_[r].empty()) continue;
            json rep = solve_level(pyramid, sweep, r);
            iterations += rep["iterations"].get<int>();
            level_reports.push_back(rep);
          }
        }
      }
    } else {
      // max_iterations 0: no level-by-level pass; the joint refinement starts from the keyframe
      // spline, on the finest pyramid level's camera and images.
      prepare_images(pyramid_.back());
    }
    if (s_.joint_iterations > 0) {
      if (retracking()) {
        // The tracks again, at full size, their optical flow started from the flow the motion
        // so far predicts (a fast limb the first flow lost is searched for where that motion
        // put it); the joint refinement fits these. The motion so far is the level pass's or,
        // without one, a first joint refinement's on the first tracks.
        if (!level_pass()) {
          json first = solve_joint();
          iterations += first["iterations"].get<int>();
          level_reports.push_back(first);
        }
        compute_views();
        std::vector<Kinematics> predicted(end_ - begin_ + 1);
        for (int i = 0; i <= end_ - begin_; ++i) predicted[i] = views_[i].kin;
        const Clock::time_point t_retrack = Clock::now();
        compute_tracks(&predicted);
        done_units_ += s_.joint_iterations + 1;
        retrack_seconds = seconds_since(t_retrack);
      }
      json rep = solve_joint();
      iterations += rep["iterations"].get<int>();
      level_reports.push_back(rep);
    }

    // Per-frame photometric error on the finest fitted level.
    report_progress("finish", -1, -1, -1, -1, 0, 0.99);
    compute_views();
    Motion motion;
    motion.fps = shot_.fps;
    for (int f = begin_; f <= end_; ++f) {
      MotionFrame mf;
      mf.frame = f;
      mf.pose = views_[f - begin_].pose;
      mf.error = frame_error(f);
      motion.frames.push_back(mf);
    }
    motion.spline = spline_.motion_spline();
    compute_joints(model_, motion);
    motion.report = {{"seconds", seconds_since(start)},
                     {"footage_seconds", footage_seconds},
                     {"track_seconds", track_seconds},
                     {"frames", end_ - begin_ + 1},
                     {"iterations", iterations},
                     {"settings", settings_to_json(s_)},
                     {"knots", spline_.knot_count()},
                     {"pyramid_levels", pyramid_},
                     {"knot_spacing_frames", knot_spacing_frames(s_, shot_.fps)},
                     {"levels", level_reports}};
    if (uses_flow()) {
      motion.report["track_level"] = track_level();
      // DIS's finest scale for each stretch between keys (and the range's ends), in order.
      motion.report["track_finest_scales"] = track_finest_scales_;
      if (s_.tracks > 0) {
        motion.report["tracks_dropped_at_keys"] = tracks_dropped_at_keys_;
        motion.report["track_targets"] = track_target_count();
        if (unseen_known_) motion.report["unseen_at_keys"] = unseen_to_json(unseen_);
      }
    }
    if (retracking()) motion.report["retrack_seconds"] = retrack_seconds;
    return motion;
  }

 private:
  void check_cancel() const {
    if (opt_.cancel && opt_.cancel->load()) throw Cancelled();
  }

  // Where the level-by-level solve starts on the progress bar: after the footage (10 %) and,
  // with point tracks, their optical flow (about a third of a default solve).
  double solve_fraction_start() const { return uses_flow() ? 0.35 : 0.1; }
  // The progress bar's position once `units` of the solve's total_units_ are done.
  double solve_fraction(double units) const {
    return solve_fraction_start() +
           (0.99 - solve_fraction_start()) * units / std::max(1, total_units_);
  }
  // The optical flow is computed for the point tracks and the frame-to-frame flow term.
  bool uses_flow() const { return s_.tracks > 0 || s_.flow > 0; }
  bool retracking() const { return s_.retrack && s_.joint_iterations > 0 && uses_flow(); }
  // The paper's level-by-level pass runs unless max_iterations is 0.
  bool level_pass() const { return s_.max_iterations > 0; }

  void report_progress(const char* stage, int pyramid, int sweep, int level, int iteration,
                       double cost, double fraction) const {
    check_cancel();
    if (!opt_.progress) return;
    SolveProgress p;
    p.stage = stage;
    p.pyramid = pyramid;
    p.sweep = sweep;
    p.level = level;
    p.iteration = iteration;
    p.cost = cost;
    p.fraction = fraction;
    opt_.progress(p);
  }

  Motion motion_from_keyframe_spline(const MotionSpline& spline) const {
    Motion m;
    m.fps = shot_.fps;
    for (int f = begin_; f <= end_; ++f) {
      MotionFrame mf;
      mf.frame = f;
      mf.pose = spline.evaluate(model_, f);
      m.frames.push_back(mf);
    }
    m.spline = spline;
    compute_joints(model_, m);
    return m;
  }

  void build_spline(const MotionSpline& initial) {
    spline_.knots = solver_knots(shot_, knot_spacing_frames(s_, shot_.fps), &spline_.is_key);
    const bool tied = s_.tangents == TangentRule::CatmullRom;
    spline_.position = track_from(initial.root_position, spline_.knots, spline_.is_key, tied);
    spline_.rotation.clear();
    for (const HermiteTrack& h : initial.rotation) {
      spline_.rotation.push_back(track_from(h, spline_.knots, spline_.is_key, tied));
    }
  }

  // The camera does not move (one camera per shot): the per-pixel, per-channel median of up to
  // 31 frames spread over the range is the background wherever the person moves on. `frames`
  // are the range's images (CV_32F, any number of channels).
  cv::Mat median_background(const std::vector<cv::Mat>& frames) const {
    const int n = static_cast<int>(frames.size());
    const int samples = std::min(n, 31);
    const int channels = frames[0].channels();
    cv::Mat background(frames[0].size(), frames[0].type());
    std::vector<float> values(samples);
    for (int y = 0; y < background.rows; ++y) {
      check_cancel();
      float* out = background.ptr<float>(y);
      for (int x = 0; x < background.cols * channels; ++x) {
        for (int i = 0; i < samples; ++i) {
          values[i] = frames[samples > 1 ? i * (n - 1) / (samples - 1) : 0].ptr<float>(y)[x];
        }
        std::nth_element(values.begin(), values.begin() + samples / 2, values.end());
        out[x] = values[samples / 2];
      }
    }
    return background;
  }

  // Foreground masks at pyramid level `pyramid` (the silhouette term's at its level, the
  // background pull's): a pixel is foreground when its colour differs from the per-pixel median
  // of the range (the background: the camera does not move) by more than silhouette_tau
  // (Euclidean, 0-1 BGR) after a light blur; an opening removes specks of noise and compression.
  void compute_masks(int pyramid) { masks_ = foreground_masks(pyramid); }
  std::vector<cv::Mat> foreground_masks(int pyramid) {
    const int n = end_ - begin_ + 1;
    std::vector<cv::Mat> colour(n);
    for (int i = 0; i < n; ++i) {
      cv::Mat image = footage_.colour[i];
      for (int l = footage_.colour_level; l < pyramid; ++l) {
        cv::Mat down;
        cv::pyrDown(image, down);
        image = down;
      }
      // Into a new image: `image` may still be the footage's own.
      cv::GaussianBlur(image, colour[i], cv::Size(), 1.0);
    }
    const cv::Mat background = median_background(colour);
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3));
    const float tau2 = static_cast<float>(s_.silhouette_tau * s_.silhouette_tau);
    std::vector<cv::Mat> masks(n);
    for (int i = 0; i < n; ++i) {
      check_cancel();
      cv::Mat mask(background.size(), CV_8U);
      for (int y = 0; y < mask.rows; ++y) {
        const cv::Vec3f* c = colour[i].ptr<cv::Vec3f>(y);
        const cv::Vec3f* bg = background.ptr<cv::Vec3f>(y);
        unsigned char* m = mask.ptr<unsigned char>(y);
        for (int x = 0; x < mask.cols; ++x) {
          const cv::Vec3f d = c[x] - bg[x];
          m[x] = d.dot(d) > tau2 ? 255 : 0;
        }
      }
      cv::morphologyEx(mask, masks[i], cv::MORPH_OPEN, kernel);
    }
    return masks;
  }

  // Background pull (background_pull > 0): at frame f, a model point whose pixel the footage
  // shows as background is pulled to the nearest foreground pixel the model leaves uncovered
  // there (at the pose the joint refinement starts from). The masks are made at the first
  // pyramid level at most 500 px wide (pull_level); a pixel that is foreground in more than
  // background_pull_share of the range is not trusted as background (the median there may be
  // the person, standing).
  struct BackgroundPull {
    Camera camera;
    std::vector<cv::Mat> foreground;  // per frame, CV_8U 255/0
    cv::Mat trusted;                  // CV_8U 255 where a background pixel is trusted
  };
  // Made once per solve (a retrack runs the joint refinement twice): they depend on the footage
  // alone.
  const BackgroundPull& background_pull_masks() {
    if (!pull_masks_.foreground.empty()) return pull_masks_;
    BackgroundPull& bp = pull_masks_;
    bp.camera = pyramid_camera(shot_.camera, pull_level());
    bp.foreground = foreground_masks(pull_level());
    cv::Mat share = cv::Mat::zeros(bp.foreground[0].size(), CV_32F);
    for (const cv::Mat& m : bp.foreground) cv::accumulate(m / 255, share);
    share /= static_cast<double>(bp.foreground.size());
    bp.trusted = share <= s_.background_pull_share;
    return bp;
  }
  BackgroundPull pull_masks_;  // background_pull_masks()'s, once made
  // One frame's pull targets: for every pixel of the masks' level, the nearest foreground pixel
  // the model leaves uncovered (its link ids at the pose the joint refinement starts from), as
  // a label, its pixel and the distance to it (pixels of that level).
  struct PullFrame {
    cv::Mat label, distance;
    std::vector<cv::Point> at;  // label -> pixel
  };
  PullFrame pull_frame(const BackgroundPull& bp, int fb) {
    PullFrame pf;
    LinkIdBuffer ids;
    render_link_ids(model_, bp.camera, views_[fb].kin, ids);
    const cv::Mat& fg = bp.foreground[fb];
    if (ids.width != fg.cols || ids.height != fg.rows)
      throw std::logic_error("background pull: link ids and masks differ in size");
    cv::Mat src(fg.size(), CV_8U);  // zero at the targets: uncovered foreground
    for (int y = 0; y < fg.rows; ++y) {
      const unsigned char* m = fg.ptr<unsigned char>(y);
      unsigned char* o = src.ptr<unsigned char>(y);
      for (int x = 0; x < fg.cols; ++x)
        o[x] = m[x] && ids.id[static_cast<size_t>(y) * ids.width + x] < 0 ? 0 : 255;
    }
    cv::distanceTransform(src, pf.distance, pf.label, cv::DIST_L2, cv::DIST_MASK_5,
                          cv::DIST_LABEL_PIXEL);
    pf.at.resize(1);
    for (int y = 0; y < src.rows; ++y) {
      const unsigned char* sp = src.ptr<unsigned char>(y);
      const int* lp = pf.label.ptr<int>(y);
      for (int x = 0; x < src.cols; ++x) {
        if (sp[x]) continue;
        if (lp[x] >= static_cast<int>(pf.at.size())) pf.at.resize(lp[x] + 1);
        pf.at[lp[x]] = cv::Point(x, y);
      }
    }
    return pf;
  }
  // The masks' level: the first at most 500 px wide (640: half size; 1920: a quarter), which
  // keeps the colour images they are made from small on long HD shots.
  int pull_level() const {
    int level = 0;
    while ((shot_.camera.width >> level) > 500) ++level;
    return level;
  }
  // The finest level colour images are kept at (-1: none): the silhouette's and the pull's.
  int colour_level() const {
    int level = -1;
    if (s_.silhouette > 0) level = *std::min_element(pyramid_.begin(), pyramid_.end());
    if (s_.background_pull > 0) level = level < 0 ? pull_level() : std::min(level, pull_level());
    return level;
  }
  void prepare_images(int pyramid) {
    camera_ = pyramid_camera(shot_.camera, pyramid);
    images_.clear();
    foreground_.clear();
    for (int f = begin_; f <= end_; ++f) {
      check_cancel();
      cv::Mat img = footage_.image(pyramid, f);
      if (s_.blur > 0) {
        cv::Mat blurred;
        cv::GaussianBlur(img, blurred, cv::Size(), s_.blur);
        img = blurred;
      }
      images_.push_back(std::make_unique<ImageSampler>(img));
    }
    masks_.clear();
    if (s_.silhouette > 0) compute_masks(pyramid);
    if (s_.foreground <= 0) return;
    // The camera does not move (one camera per shot): the per-pixel median over the range is
    // the background wherever the person moves on. A pixel's foreground likelihood is how far it
    // is from the background, 1 - exp(-(i - b)^2 / tau^2), blurred to widen the basin.
    const cv::Mat background = median_background(footage_.levels[pyramid]);
    const float inv_tau2 = static_cast<float>(1.0 / (s_.foreground_tau * s_.foreground_tau));
    for (int f = begin_; f <= end_; ++f) {
      check_cancel();
      cv::Mat diff = footage_.image(pyramid, f) - background;
      cv::Mat fg(diff.size(), CV_32F);
      for (int y = 0; y < diff.rows; ++y) {
        for (int x = 0; x < diff.cols; ++x) {
          const float d = diff.at<float>(y, x);
          fg.at<float>(y, x) = 1.0f - std::exp(-d * d * inv_tau2);
        }
      }
      if (s_.foreground_blur > 0) {
        cv::Mat blurred;
        cv::GaussianBlur(fg, blurred, cv::Size(), s_.foreground_blur);
        fg = blurred;
      }
      foreground_.push_back(std::make_unique<ImageSampler>(fg));
    }
  }

  // Point tracks (tracks > 0): dense optical flow (DIS) between consecutive frames, both ways,
  // at pyramid level track_pyramid; every model point visible at a keyframe (whose pose is the
  // artist's, exact) is followed frame by frame towards the neighbouring keys while the forward
  // and backward flows agree. tracks_[frame][point] holds up to two targets (slot 0: from the
  // key before, slot 1: from the key after), in pixels of track_camera_.
  struct TrackTarget {
    float u = 0, v = 0, steps = -1;  // steps < 0: none
  };
  // A pixel of camera `from` in camera `to`, two pyramid levels of the same camera.
  static Eigen::Vector2d pixel_in(const Camera& from, const Camera& to, double u, double v) {
    return Eigen::Vector2d((u - from.cx) / from.fx * to.fx + to.cx,
                           (v - from.cy) / from.fy * to.fy + to.cy);
  }
  static Eigen::Vector2d flow_at(const cv::Mat& flow, double u, double v) {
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
  // The pyramid level of the flow: track_pyramid, or coarser until the image is at most
  // track_max_width wide (with the default 1000: 640 stays, 1280 -> 640, 1920 -> 960).
  int track_level() const {
    int level = s_.track_pyramid;
    while (s_.track_max_width > 0 && level < 5 &&
           (shot_.camera.width >> level) > s_.track_max_width)
      ++level;
    return level;
  }
  // The optical flow a motion predicts from pose `from` to pose `to` inside `box` (pixels of
  // track_camera_): a body pixel moves with the front-most link there, the background stays
  // (the camera does not move).
  cv::Mat predicted_flow(const Kinematics& from, const Kinematics& to, const cv::Rect& box) const {
    LinkIdBuffer ids;
    render_link_ids(model_, track_camera_, from, ids);
    cv::Mat flow(box.size(), CV_32FC2, cv::Scalar(0, 0));
    const Eigen::Matrix3d Rc = track_camera_.world_to_camera.topLeftCorner<3, 3>();
    const Eigen::Vector3d tc = track_camera_.world_to_camera.topRightCorner<3, 1>();
    for (int y = 0; y < box.height; ++y) {
      cv::Vec2f* row = flow.ptr<cv::Vec2f>(y);
      for (int x = 0; x < box.width; ++x) {
        const int u = box.x + x, v = box.y + y;
        const int l = ids.at(u, v);
        if (l < 0) continue;
        const double z = ids.depth[static_cast<size_t>(v) * ids.width + u];
        const Eigen::Vector3d xc((u - track_camera_.cx) / track_camera_.fx * z,
                                 (v - track_camera_.cy) / track_camera_.fy * z, z);
        const Eigen::Vector3d xw = Rc.transpose() * (xc - tc);
        const Eigen::Vector3d moved =
            to.joint[l] + to.rotation[l] * (from.rotation[l].transpose() * (xw - from.joint[l]));
        double pu, pv, pz;
        if (!track_camera_.project(moved, &pu, &pv, &pz)) continue;
        row[x] = cv::Vec2f(static_cast<float>(pu - u), static_cast<float>(pv - v));
      }
    }
    return flow;
  }

  // The box (x0, y0, x1, y1) of a pose's joints and tips in the flow's image (track_camera_),
  // grown from `box`; empty (x1 < x0) when none is in front of the camera.
  std::array<double, 4> image_box(const Kinematics& kin,
                                  std::array<double, 4> box = {1e9, 1e9, -1e9, -1e9},
                                  const Camera* camera = nullptr) const {
    const Camera& cam = camera ? *camera : track_camera_;
    for (int l = 0; l < model_.size(); ++l) {
      for (const Eigen::Vector3d& x : {kin.joint[l], kin.tip[l]}) {
        double u, v, z;
        if (!cam.project(x, &u, &v, &z) || z < 1e-3) continue;
        box = {std::min(box[0], u), std::min(box[1], v), std::max(box[2], u), std::max(box[3], v)};
      }
    }
    return box;
  }

  void compute_tracks(const std::vector<Kinematics>* predicted = nullptr) {
    // With retrack the first tracks (for the level pass) are made at half size, if the flow's
    // level is the full one: the second pass makes the full-size ones.
    const int wanted = retracking() && !predicted ? std::max(track_level(), 1) : track_level();
    const int level = std::min<int>(wanted, static_cast<int>(footage_.levels.size()) - 1);
    track_camera_ = pyramid_camera(shot_.camera, level);
    const int n = end_ - begin_ + 1;
    std::vector<cv::Mat> grey(n), forward(n),
        backward(n);  // forward[i]: i -> i+1, backward[i]: i -> i-1
    // Blurred first (track_blur): rendered and real footage is grainy, and on low-contrast parts
    // (a bare foot on tiles) the noise alone breaks the forward-backward check within a frame.
    for (int i = 0; i < n; ++i) {
      footage_.image(level, begin_ + i).convertTo(grey[i], CV_8U, 255.0);
      if (s_.track_blur > 0) cv::GaussianBlur(grey[i], grey[i], cv::Size(0, 0), s_.track_blur);
    }
    // The flow is needed only around the person: for frame pair (i, i + 1), rect[i] is the box
    // of the keyframe spline's joints and tips at both frames, widened by a third of its size
    // + 16 px (the spline can be that far off between keys).
    std::vector<cv::Rect> rect(n);
    std::vector<double> person_height(n, 0.0);  // of the spline's joints and tips, pixels
    {
      const int W = grey[0].cols, H = grey[0].rows;
      for (int i = 0; i + 1 < n; ++i) {
        const auto [x0, y0, x1, y1] = image_box(initial_kin_[i + 1], image_box(initial_kin_[i]));
        if (x1 < x0) continue;
        person_height[i] = y1 - y0;
        const double m = std::max(x1 - x0, y1 - y0) / 3 + 16;
        const int ax = std::clamp(static_cast<int>(x0 - m), 0, W - 1);
        const int ay = std::clamp(static_cast<int>(y0 - m), 0, H - 1);
        const int bx = std::clamp(static_cast<int>(x1 + m) + 1, ax + 1, W);
        const int by = std::clamp(static_cast<int>(y1 + m) + 1, ay + 1, H);
        rect[i] = cv::Rect(ax, ay, bx - ax, by - ay);
      }
    }
    tracks_.assign(n, std::vector<std::array<TrackTarget, 2>>(point_offset_.back()));
    // Segment by segment between the keys (and the ends of the range), so that only one
    // segment's flows are held at a time: its forward and backward flows in two threads (DIS
    // itself is mostly serial), then the tracks from the key at its start (forwards) and from
    // the key at its end (backwards).
    std::vector<int> stops = {begin_, end_};
    stops.insert(stops.end(), key_frames_.begin(), key_frames_.end());
    std::sort(stops.begin(), stops.end());
    stops.erase(std::unique(stops.begin(), stops.end()), stops.end());
    std::atomic<bool> stopped{false};
    int pairs_done = 0;
    pair_flows_.assign(s_.flow > 0 ? n : 0, PairFlow());
    track_finest_scales_.clear();
    tracks_dropped_at_keys_ = 0;
    for (size_t si = 0; si + 1 < stops.size(); ++si) {
      const int a = stops[si] - begin_, b = stops[si + 1] - begin_;
      // "auto": DIS down to the flow level's full size where the person is short in the image
      // (far away, or small footage): at half size a limb there is narrower than DIS's 8-pixel
      // patches, and the search that small costs no more than a near person's at half size.
      int finest = s_.track_finest_scale;
      if (finest < 0) {
        const double tallest =
            *std::max_element(person_height.begin() + a, person_height.begin() + b);
        finest = tallest < s_.track_auto_height ? 0 : 1;
      }
      track_finest_scales_.push_back(finest);
      auto flows = [&](bool fwd) {
        cv::Ptr<cv::DISOpticalFlow> dis =
            cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
        // Sparser patches and fewer descent steps than the preset: as accurate on the samples'
        // tracks, a third faster.
        dis->setPatchStride(4);
        dis->setGradientDescentIterations(12);
        dis->setFinestScale(finest);
        // Less smoothing than OpenCV's 20 keeps a thin limb's flow apart from what is behind it.
        dis->setVariationalRefinementAlpha(static_cast<float>(s_.track_smoothness));
        for (int i = a; i < b && !stopped.load(); ++i) {
          if (opt_.cancel && opt_.cancel->load()) stopped = true;
          // Progress from the calling thread only, and without check_cancel's throw (the other
          // thread must be joined first).
          if (fwd && opt_.progress) {
            SolveProgress p;
            p.stage = "tracks";
            const double done = double(pairs_done++) / std::max(1, n - 1);
            p.fraction = predicted ? solve_fraction(done_units_ + done * (s_.joint_iterations + 1))
                                   : 0.1 + (solve_fraction_start() - 0.1) * done;
            opt_.progress(p);
          }
          if (rect[i].width < 16 || rect[i].height < 16) continue;
          // DIS wants continuous images: copy the boxes.
          const cv::Mat ia = grey[i](rect[i]).clone(), ib = grey[i + 1](rect[i]).clone();
          try {
            // A predicted flow of the box's size starts DIS's search (OpenCV uses a flow passed
            // in as the initial approximation).
            if (predicted) {
              (fwd ? forward[i] : backward[i + 1]) =
                  fwd ? predicted_flow((*predicted)[i], (*predicted)[i + 1], rect[i])
                      : predicted_flow((*predicted)[i + 1], (*predicted)[i], rect[i]);
            }
            if (fwd) {
              dis->calc(ia, ib, forward[i]);
            } else {
              dis->calc(ib, ia, backward[i + 1]);
            }
          } catch (const cv::Exception&) {
            (fwd ? forward[i] : backward[i + 1]) = cv::Mat();  // no flow: tracks stop here
          }
        }
      };
      std::thread other(flows, false);
      flows(true);
      other.join();
      check_cancel();
      const bool from_start = std::binary_search(key_frames_.begin(), key_frames_.end(), stops[si]);
      const bool from_end =
          std::binary_search(key_frames_.begin(), key_frames_.end(), stops[si + 1]);
      if (from_start && s_.tracks > 0)
        follow_tracks(stops[si], stops[si + 1], rect, forward, backward);
      if (from_end && s_.tracks > 0)
        follow_tracks(stops[si + 1], stops[si], rect, forward, backward);
      if (from_start && from_end && s_.tracks > 0 && s_.track_key_check > 0) {
        tracks_dropped_at_keys_ += check_tracks_at_key(stops[si], stops[si + 1]);
        tracks_dropped_at_keys_ += check_tracks_at_key(stops[si + 1], stops[si]);
      }
      if (s_.flow > 0) {
        // Kept for the frame-to-frame flow term, a quarter of the size each way.
        for (int i = a; i < b; ++i) {
          PairFlow& pf = pair_flows_[i];
          pf.rect = rect[i];
          if (forward[i].empty() || backward[i + 1].empty()) continue;
          cv::resize(forward[i], pf.forward, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
          cv::resize(backward[i + 1], pf.backward, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
        }
      }
      for (int i = a; i <= b; ++i) {
        if (i < b) forward[i].release();
        if (i > a) backward[i].release();
      }
    }
  }

  // The tracks from keyframe `key` that reach keyframe `stop` are checked against the artist's
  // pose there: a track that lands farther than track_key_check times the person's height from
  // its point's pixel followed something else on the way (most often an occluder that covered
  // the point at the key or passed over it, its edge carrying the track along) and is dropped,
  // every step of it. Whether the pose hides the point there is not asked: on a small body the
  // z-buffer gives many points near a joint to the next link. Returns how many were dropped.
  int check_tracks_at_key(int key, int stop) {
    const Kinematics& kin = initial_kin_[stop - begin_];  // the keyframe's pose: the artist's
    const std::array<double, 4> box = image_box(kin);
    const double reach = s_.track_key_check * std::max(0.0, box[3] - box[1]);
    const int steps = std::abs(stop - key), dir = stop > key ? 1 : -1, slot = dir > 0 ? 0 : 1;
    int dropped = 0;
    for (int d = 0; d < model_.size(); ++d) {
      for (int i = 0; i < static_cast<int>(points_[d].size()); ++i) {
        const int pi = point_offset_[d] + i;
        const TrackTarget& end = tracks_[stop - begin_][pi][slot];
        if (end.steps != steps) continue;  // ended before the key
        double u, v, z;
        const Eigen::Vector3d x = kin.joint[d] + kin.rotation[d] * points_[d][i].rest;
        if (track_camera_.project(x, &u, &v, &z) && std::hypot(end.u - u, end.v - v) <= reach)
          continue;
        ++dropped;
        for (int f = key + dir; f != stop + dir; f += dir) tracks_[f - begin_][pi][slot].steps = -1;
      }
    }
    return dropped;
  }

  // How many (frame, point, direction) targets the tracks give the solve.
  long track_target_count() const {
    long n = 0;
    for (const auto& frame : tracks_)
      for (const auto& point : frame)
        for (const TrackTarget& t : point) n += t.steps > 0;
    return n;
  }

  // Follows every model point visible at keyframe `key` frame by frame towards `stop` (one
  // step past it is never taken) while the forward and backward flows agree.
  void follow_tracks(int key, int stop, const std::vector<cv::Rect>& rect,
                     const std::vector<cv::Mat>& forward, const std::vector<cv::Mat>& backward) {
    const int dir = stop > key ? 1 : -1;
    const double w = track_camera_.width, h = track_camera_.height;
    Kinematics kin;
    forward_kinematics(model_, spline_.pose(model_, key), kin);
    LinkIdBuffer ids;
    render_link_ids(model_, track_camera_, kin, ids);
    for (int d = 0; d < model_.size(); ++d) {
      for (int i = 0; i < static_cast<int>(points_[d].size()); ++i) {
        double u0, v0;
        if (!point_visible(model_, track_camera_, kin, ids, d, points_[d][i], s_.min_facing, 2.0,
                           &u0, &v0))
          continue;
        Eigen::Vector2d p(u0, v0);
        for (int f = key; f != stop; f += dir) {
          const int fi = f - begin_;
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
          // A fast step may be off by more than a slow one (DIS's error grows with the
          // displacement, and a plain limb's flow is set by its edges): the tolerance grows with
          // the step. A track that still strays is dropped at the next key (track_key_check).
          if ((back - p).norm() >
              std::max(s_.track_consistency, s_.track_consistency_relative * (q - p).norm()))
            break;
          p = q;
          TrackTarget& t = tracks_[fi + dir][point_offset_[d] + i][dir > 0 ? 0 : 1];
          t.u = static_cast<float>(p.x());
          t.v = static_cast<float>(p.y());
          t.steps = static_cast<float>(std::abs(f + dir - key));
        }
      }
    }
  }

  void compute_views() {
    views_.resize(end_ - begin_ + 1);
    for (int f = begin_; f <= end_; ++f) {
      FrameView& v = views_[f - begin_];
      v.pose = spline_.pose(model_, f);
      forward_kinematics(model_, v.pose, v.kin);
      render_link_ids(model_, camera_, v.kin, v.ids);
    }
  }

  const ImageSampler& image(int f) const { return *images_[f - begin_]; }
  const ImageSampler& foreground(int f) const { return *foreground_[f - begin_]; }

  // A link's joint torque depends only on its ancestors' and its subtree's motion: per link, the
  // body reduced to those links (the root keeps the whole body, without gravity: its wrench is
  // penalised for the effort of the motion, not for carrying the body's weight).
  struct TorqueModel {
    Model model;
    std::vector<int> links;  // original index of each reduced link
    int link = 0;            // the link itself in the reduced model
  };
  void build_torque_models() {
    torque_models_.clear();
    for (int l = 0; l < model_.size(); ++l) {
      TorqueModel tm;
      std::vector<int> index(model_.size(), -1);
      for (int i = 0; i < model_.size(); ++i) {
        bool keep = model_.links[l].parent < 0;
        for (int a = l; a >= 0 && !keep; a = model_.links[a].parent) keep = a == i;  // ancestor
        for (int a = i; a >= 0 && !keep; a = model_.links[a].parent) keep = a == l;  // subtree
        if (!keep) continue;
        Link link = model_.links[i];
        link.parent = link.parent < 0 ? -1 : index[link.parent];
        index[i] = static_cast<int>(tm.links.size());
        tm.links.push_back(i);
        tm.model.links.push_back(link);
      }
      tm.model.gravity = model_.links[l].parent < 0 ? Eigen::Vector3d::Zero() : model_.gravity;
      finalize_model(tm.model);
      tm.link = index[l];
      torque_models_.push_back(std::move(tm));
    }
  }
  Pose reduced_pose(const TorqueModel& tm, const Pose& pose) const {
    Pose p;
    p.root_position = pose.root_position;
    for (int i : tm.links) p.rotations.push_back(pose.rotations[i]);
    return p;
  }

  // Points carried by link l at this level, each as (owner link, point index): its own and
  // (subtree_points) its descendants', these thinned evenly to at most carried_points.
  std::vector<std::pair<int, int>> carried_points(int l) const {
    std::vector<std::pair<int, int>> own, others;
    for (int i = 0; i < static_cast<int>(points_[l].size()); ++i) own.push_back({l, i});
    if (s_.subtree_points) {
      for (int d = l + 1; d < model_.size(); ++d) {
        bool in_subtree = false;
        for (int a = model_.links[d].parent; a >= 0 && !in_subtree; a = model_.links[a].parent)
          in_subtree = a == l;
        if (!in_subtree) continue;
        for (int i = 0; i < static_cast<int>(points_[d].size()); ++i) others.push_back({d, i});
      }
    }
    const size_t budget = static_cast<size_t>(s_.carried_points);
    if (others.size() > budget) {
      std::vector<std::pair<int, int>> thinned;
      for (size_t j = 0; j < budget; ++j) thinned.push_back(others[j * others.size() / budget]);
      others.swap(thinned);
    }
    own.insert(own.end(), others.begin(), others.end());
    return own;
  }

  // The keyframes whose images anchor frame f, with weights: the nearest one (anchor_keys 1,
  // weight 1), or the nearest before and after (anchor_keys 2, weights falling linearly from 1
  // at the key to 0 at the other key).
  std::vector<std::pair<int, double>> anchors_of(int f) const {
    std::vector<std::pair<int, double>> out;
    const auto it = std::lower_bound(key_frames_.begin(), key_frames_.end(), f);
    if (it != key_frames_.end() && *it == f) return out;  // a keyframe anchors itself exactly
    const int next = it != key_frames_.end() ? *it : -1;
    const int prev = it != key_frames_.begin() ? *(it - 1) : -1;
    if (s_.anchor_keys == 1) {
      if (prev >= 0 && (next < 0 || f - prev <= next - f)) {
        out.push_back({prev, 1.0});
      } else if (next >= 0) {
        out.push_back({next, 1.0});
      }
      return out;
    }
    const double gap = (prev >= 0 && next >= 0) ? double(next - prev)
                       : prev >= 0              ? double(end_ - prev + 1)
                                                : double(next - begin_ + 1);
    if (prev >= 0) out.push_back({prev, 1.0 - (f - prev) / gap});
    if (next >= 0) out.push_back({next, 1.0 - (next - f) / gap});
    return out;
  }

  struct Uncovered {
    double u, v, radius;
    int link;
  };
  std::vector<std::vector<Uncovered>> uncovered_pixels() const {
    std::vector<std::vector<Uncovered>> out(end_ - begin_ + 1);
    if (s_.silhouette <= 0 || masks_.empty()) return out;
    const int n = model_.size();
    std::vector<Eigen::Vector2d> a(n), b(n);
    std::vector<double> ra(n), rb(n);
    std::vector<char> ok(n);
    for (int f = begin_; f <= end_; ++f) {
      if (std::binary_search(key_frames_.begin(), key_frames_.end(), f)) continue;
      const FrameView& v = views_[f - begin_];
      for (int l = 0; l < n; ++l) {
        double za, zb;
        ok[l] = camera_.project(v.kin.joint[l], &a[l].x(), &a[l].y(), &za) &&
                camera_.project(v.kin.tip[l], &b[l].x(), &b[l].y(), &zb) && za > 1e-3 && zb > 1e-3;
        if (!ok[l]) continue;
        ra[l] = model_.links[l].radius_joint * camera_.fx / za;
        rb[l] = model_.links[l].radius_tip * camera_.fx / zb;
      }
      const cv::Mat& mask = masks_[f - begin_];
      const int stride = s_.silhouette_stride;
      for (int y = stride / 2; y < mask.rows; y += stride) {
        const unsigned char* row = mask.ptr<unsigned char>(y);
        for (int x = stride / 2; x < mask.cols; x += stride) {
          if (!row[x] || v.ids.at(x, y) >= 0) continue;
          const Eigen::Vector2d p(x, y);
          double best = s_.silhouette_reach;
          int best_link = -1;
          double best_radius = 0;
          for (int l = 0; l < n; ++l) {
            if (!ok[l]) continue;
            const Eigen::Vector2d e = b[l] - a[l];
            const double t = std::clamp((p - a[l]).dot(e) / (e.squaredNorm() + 1e-9), 0.0, 1.0);
            const double radius = ra[l] + t * (rb[l] - ra[l]);
            const double d = (a[l] + t * e - p).norm() - radius;
            if (d < best) best = d, best_link = l, best_radius = radius;
          }
          if (best_link >= 0)
            out[f - begin_].push_back({double(x), double(y), best_radius, best_link});
        }
      }
    }
    return out;
  }

  // Where link l's parent puts it at frame index fi (the current views), with the camera.
  LinkBase link_base_at(int l, int fi) const {
    const Link& link = model_.links[l];
    if (link.parent < 0)
      return link_base(camera_, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
    const FrameView& v = views_[fi];
    return link_base(camera_, v.kin.rotation[link.parent], v.kin.joint[l]);
  }
  SegmentAt segment_at(int k, int f) const {
    SegmentAt s;
    s.t0 = spline_.knots[k];
    s.t1 = spline_.knots[k + 1];
    s.frame = f;
    return s;
  }
  // The parameter blocks of link l's segment k: (the root's position segment, then) its rotation
  // segment p0, m0, p1, m1.
  std::vector<double*> link_blocks(int l, int k) {
    Track& rot = spline_.rotation[l];
    Track& pos = spline_.position;
    std::vector<double*> b;
    if (model_.links[l].parent < 0) {
      b = {pos.value[k].data(), pos.out(k), pos.value[k + 1].data(), pos.in(k + 1)};
    }
    for (double* p : {rot.value[k].data(), rot.out(k), rot.value[k + 1].data(), rot.in(k + 1)})
      b.push_back(p);
    return b;
  }

  // Link l's joint torques by inverse dynamics over frame triples (alpha > 0).
  void add_torque(ceres::Problem& problem, int l, std::vector<ceres::ResidualBlockId>& torque_ids) {
    const Link& link = model_.links[l];
    const bool root = link.parent < 0;
    Track& rot = spline_.rotation[l];
    Track& pos = spline_.position;
    if (s_.alpha > 0) {
      for (int f = begin_ + 1; f < end_; ++f) {
        auto* fn = new LinkTorqueCost;
        const TorqueModel& tm = torque_models_[l];
        fn->model = &tm.model;
        fn->link = tm.link;
        fn->H = 1.0 / shot_.fps;
        for (int k = 0; k < 6; ++k) {
          const bool force = root && k < 3;
          fn->weight[k] =
              std::sqrt(s_.alpha) / (force ? torque_scales_[l].force : torque_scales_[l].torque);
        }
        ChainBlocks cb;  // the three frames' segments, each block once
        for (int i = 0; i < 3; ++i) {
          const int fi = f - 1 + i;
          fn->poses[i] = reduced_pose(tm, views_[fi - begin_].pose);
          const int k = spline_.segment(fi);
          TrackAt& ra = fn->rotation[i];
          ra.t0 = spline_.knots[k];
          ra.t1 = spline_.knots[k + 1];
          ra.frame = fi;
          ra.p0 = cb.index_of(rot.value[k].data(), 4);
          ra.m0 = cb.index_of(rot.out(k), 4);
          ra.p1 = cb.index_of(rot.value[k + 1].data(), 4);
          ra.m1 = cb.index_of(rot.in(k + 1), 4);
          if (root) {
            TrackAt& pa = fn->position[i];
            pa = ra;
            pa.p0 = cb.index_of(pos.value[k].data(), 3);
            pa.m0 = cb.index_of(pos.out(k), 3);
            pa.p1 = cb.index_of(pos.value[k + 1].data(), 3);
            pa.m1 = cb.index_of(pos.in(k + 1), 3);
          }
        }
        const int nres = fn->residual_count();
        if (nres == 0) {
          delete fn;
          continue;
        }
        auto* cost = new ceres::DynamicAutoDiffCostFunction<LinkTorqueCost, 8>(fn);
        for (int size : cb.sizes) cost->AddParameterBlock(size);
        cost->SetNumResiduals(nres);
        torque_ids.push_back(problem.AddResidualBlock(cost, nullptr, cb.blocks));
      }
    }
  }
  // A trunk link: its subtree holds two or more leaves (the default body's pelvis, spine and
  // chest), i.e. not a limb, the neck or the head.
  bool is_trunk(int l) const {
    int leaves = 0;
    for (int d = 0; d < model_.size(); ++d) {
      bool leaf = true, below = false;
      for (int c = 0; c < model_.size() && leaf; ++c) leaf = model_.links[c].parent != d;
      for (int a = d; a >= 0 && !below; a = model_.links[a].parent) below = a == l;
      leaves += leaf && below;
    }
    return leaves >= 2;
  }
  // True when a link that reaches the floor at the keys (see floor_ends) is l or below it.
  bool carries_floor_end(int l) const {
    for (const auto& e : floor_ends())
      for (int a = e.first; a >= 0; a = model_.links[a].parent)
        if (a == l) return true;
    return false;
  }
  // The frames strictly between the first and the last key that are not keys themselves.
  std::vector<int> frames_between_keys() const {
    std::vector<int> out;
    for (int f = std::max(begin_, key_frames_.front()); f <= std::min(end_, key_frames_.back());
         ++f)
      if (!std::binary_search(key_frames_.begin(), key_frames_.end(), f)) out.push_back(f);
    return out;
  }
  void add_depth_prior(ceres::Problem& problem, int l,
                       std::vector<ceres::ResidualBlockId>& depth_ids) {
    const Link& link = model_.links[l];
    const bool root = link.parent < 0;
    // Camera depths stay at the keyframe spline's (what monocular footage cannot see) between
    // the first and last keys. Before the first key and after the last the spline stands still
    // while the person may not, so there the depth is left to the footage and the torque term.
    if (s_.depth_prior > 0 &&
        (root || !s_.depth_prior_root_only || (s_.depth_prior_trunk && is_trunk(l)))) {
      const double w = std::sqrt(s_.depth_prior);
      const Eigen::Matrix3d Rc = camera_.world_to_camera.topLeftCorner<3, 3>();
      const Eigen::Vector3d tc = camera_.world_to_camera.topRightCorner<3, 1>();
      for (int f : frames_between_keys()) {
        const int fb = f - begin_;
        const int k = spline_.segment(f);
        const auto b = link_blocks(l, k);
        const Kinematics& kin0 = initial_kin_[fb];
        const double tip_z = (Rc * kin0.tip[l] + tc).z();
        if (root) {
          const double joint_z = (Rc * kin0.joint[l] + tc).z();
          depth_ids.push_back(problem.AddResidualBlock(
              posed_link_cost<1, DepthPriorTerm>(link, Eigen::Vector3d::Zero(), link_base_at(l, fb),
                                                 segment_at(k, f), w, joint_z),
              nullptr, b));
        }
        if (root || link.tip.norm() > 1e-6) {
          depth_ids.push_back(problem.AddResidualBlock(
              posed_link_cost<1, DepthPriorTerm>(link, link.tip, link_base_at(l, fb),
                                                 segment_at(k, f), w, tip_z),
              nullptr, b));
        }
      }
    } else if (s_.depth_prior_limbs > 0 && !root && link.tip.norm() > 1e-6 &&
               !carries_floor_end(l)) {
      // The other links but the legs (the arms, neck and head): the far end's camera depth
      // *relative to the link's joint* stays at the keyframe spline's. A link nearly square to
      // the viewing ray shows almost the same length in the image whichever way it leans along
      // the ray, so fitting its image leaves that lean to noise; the parent's own depth is left
      // free. Not the legs: their lean is what the footage (with the floor and still terms)
      // does show — a leg turns in depth above a planted foot — and holding it too took `walk2`
      // from 18.7 to 33 mm (keys every 20).
      const double w = std::sqrt(s_.depth_prior_limbs);
      const Eigen::Matrix3d Rc = camera_.world_to_camera.topLeftCorner<3, 3>();
      for (int f : frames_between_keys()) {
        const int fb = f - begin_;
        const int k = spline_.segment(f);
        const Kinematics& kin0 = initial_kin_[fb];
        const double lean = (Rc * (kin0.tip[l] - kin0.joint[l])).z();
        const LinkBase base = link_base_at(l, fb);
        depth_ids.push_back(problem.AddResidualBlock(
            posed_link_cost<1, DepthPriorTerm>(link, link.tip, base, segment_at(k, f), w,
                                               base.translation.z() + lean),
            nullptr, link_blocks(l, k)));
      }
    }
  }
  void add_norms_and_keys(ceres::Problem& problem, int l,
                          std::vector<ceres::ResidualBlockId>& norm_ids) {
    const bool root = model_.links[l].parent < 0;
    Track& rot = spline_.rotation[l];
    Track& pos = spline_.position;
    // Free quaternion knots stay near unit length.
    for (int k = 0; k < spline_.knot_count(); ++k) {
      if (spline_.is_key[k] || !problem.HasParameterBlock(rot.value[k].data())) continue;
      norm_ids.push_back(
          problem.AddResidualBlock(new ceres::AutoDiffCostFunction<QuaternionNormCost, 1, 4>(
                                       new QuaternionNormCost{std::sqrt(s_.quaternion_norm)}),
                                   nullptr, rot.value[k].data()));
    }
    // The artist's keyframe values never move; only handles and free knots do.
    for (int k = 0; k < spline_.knot_count(); ++k) {
      if (!spline_.is_key[k]) continue;
      if (problem.HasParameterBlock(rot.value[k].data()))
        problem.SetParameterBlockConstant(rot.value[k].data());
      if (root && problem.HasParameterBlock(pos.value[k].data()))
        problem.SetParameterBlockConstant(pos.value[k].data());
    }
  }

  // The pose prior of link l (pose_prior > 0, ball joints): the two directions of the quaternion
  // vector part its keyframe values use least, with their mean and spread. False when there is
  // none to add.
  bool pose_prior_of(int l, PosePriorCost* out) const {
    if (s_.pose_prior <= 0 || model_.links[l].joint != JointType::Ball) return false;
    const Track& t = spline_.rotation[l];
    std::vector<Eigen::Vector3d> v;
    for (int k = 0; k < spline_.knot_count(); ++k) {
      if (!spline_.is_key[k]) continue;
      const Eigen::Vector4d q(t.value[k][0], t.value[k][1], t.value[k][2], t.value[k][3]);
      v.push_back(q.tail<3>() / q.norm());
    }
    if (v.size() < 2) return false;
    Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
    for (const auto& x : v) M += x * x.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(M);  // ascending eigenvalues
    for (int i = 0; i < 2; ++i) {
      const Eigen::Vector3d a = eig.eigenvectors().col(i);
      double m = 0, m2 = 0;
      for (const auto& x : v) m += x.dot(a), m2 += x.dot(a) * x.dot(a);
      m /= v.size();
      const double spread = std::sqrt(std::max(0.0, m2 / v.size() - m * m));
      out->axis[i] = a;
      out->mean[i] = m;
      out->weight[i] = std::sqrt(s_.pose_prior) / (spread + s_.pose_prior_spread);
    }
    return true;
  }
  void add_pose_prior(ceres::Problem& problem, int l, std::vector<ceres::ResidualBlockId>& ids) {
    PosePriorCost prior;
    if (!pose_prior_of(l, &prior)) return;
    for (int f = begin_; f <= end_; ++f) {
      if (std::binary_search(key_frames_.begin(), key_frames_.end(), f)) continue;
      const int k = spline_.segment(f);
      const auto b = link_blocks(l, k);
      auto* fn = new PosePriorCost(prior);
      fn->seg = segment_at(k, f);
      ids.push_back(problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PosePriorCost, 2, 4, 4, 4, 4>(fn), nullptr,
          std::vector<double*>(b.end() - 4, b.end())));
    }
  }

  // A problem's terms by name, for the report.
  using Terms = std::vector<std::pair<const char*, const std::vector<ceres::ResidualBlockId>*>>;
  // Each term's number of scalar residuals (a block may hold many: the joint refinement groups a
  // link's points at a frame).
  static json residual_counts(const ceres::Problem& problem, const Terms& terms) {
    json out = json::object();
    for (const auto& [name, ids] : terms) {
      size_t n = 0;
      for (const ceres::ResidualBlockId id : *ids)
        n += problem.GetCostFunctionForResidualBlock(id)->num_residuals();
      out[name] = n;
    }
    return out;
  }
  // Each term's cost and their total.
  json costs_of(ceres::Problem& problem, const Terms& terms) const {
    json out = json::object();
    double total = 0;
    for (const auto& [name, ids] : terms) {
      const double c = cost_of(problem, *ids);
      out[name] = c;
      total += c;
    }
    out["total"] = total;
    return out;
  }
  // The cost of some residual blocks of `problem` (0 for none).
  double cost_of(ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& ids) const {
    if (ids.empty()) return 0.0;
    ceres::Problem::EvaluateOptions eo;
    eo.residual_blocks = ids;
    eo.num_threads = s_.threads;
    double c = 0;
    problem.Evaluate(eo, &c, nullptr, nullptr, nullptr);
    return c;
  }
  // Levenberg-Marquardt on `problem` for at most `iterations`, with progress as (pyramid, sweep,
  // level; -1 for the joint refinement) and cancellation after every iteration; fills rep's
  // final term costs, iterations, termination and seconds.
  void run_problem(ceres::Problem& problem, int iterations, int pyramid, int sweep, int level,
                   const std::function<json()>& term_costs, Clock::time_point t0, json& rep) {
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    options.max_num_iterations = iterations;
    options.num_threads = s_.threads;
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    options.function_tolerance = 1e-5;
    const int units_before = done_units_;
    LevelCallback callback([&](const ceres::IterationSummary& it) {
      if (opt_.cancel && opt_.cancel->load()) return false;
      done_units_ = units_before + std::min(it.iteration + 1, iterations + 1);
      if (opt_.progress) {
        SolveProgress p;
        p.stage = "solve";
        p.pyramid = pyramid;
        p.sweep = sweep;
        p.level = level;
        p.iteration = it.iteration;
        p.cost = it.cost;
        p.fraction = solve_fraction(done_units_);
        opt_.progress(p);
      }
      return true;
    });
    options.callbacks.push_back(&callback);
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    check_cancel();
    done_units_ = units_before + iterations + 1;
    rep["final"] = term_costs();
    rep["iterations"] = static_cast<int>(summary.iterations.size()) - 1;
    rep["termination"] = ceres::TerminationTypeToString(summary.termination_type);
    rep["seconds"] = seconds_since(t0);
  }

  // The leaf links that touch the floor at some keyframe (their joint or tip within 5 cm of the
  // lowest joint or tip of all keyframe poses), each with the lowest height its joint and its tip
  // reach at the keys.
  std::vector<std::pair<int, std::array<double, 2>>> floor_ends() const {
    double floor = std::numeric_limits<double>::infinity();
    for (int key : key_frames_) {
      const Kinematics& kin = initial_kin_[key - begin_];
      for (int l = 0; l < model_.size(); ++l)
        floor = std::min({floor, kin.joint[l].z(), kin.tip[l].z()});
    }
    std::vector<char> has_child(model_.size(), 0);
    for (const Link& link : model_.links)
      if (link.parent >= 0) has_child[link.parent] = 1;
    std::vector<std::pair<int, std::array<double, 2>>> out;
    for (int l = 0; l < model_.size(); ++l) {
      if (has_child[l]) continue;
      std::array<double, 2> low = {std::numeric_limits<double>::infinity(),
                                   std::numeric_limits<double>::infinity()};
      for (int key : key_frames_) {
        const Kinematics& kin = initial_kin_[key - begin_];
        low[0] = std::min(low[0], kin.joint[l].z());
        low[1] = std::min(low[1], kin.tip[l].z());
      }
      if (std::min(low[0], low[1]) < floor + 0.05) out.push_back({l, low});
    }
    return out;
  }

  // The chain root ... d at frame f, its segments' blocks added to `cb`.
  ChainFrame chain_frame(int d, int f, ChainBlocks& cb) {
    ChainFrame cf;
    for (int a = d; a >= 0; a = model_.links[a].parent) cf.chain.push_back(a);
    std::reverse(cf.chain.begin(), cf.chain.end());
    const int k = spline_.segment(f);
    cf.seg = segment_at(k, f);
    Track& pos = spline_.position;
    cf.pos = {cb.index_of(pos.value[k].data(), 3), cb.index_of(pos.out(k), 3),
              cb.index_of(pos.value[k + 1].data(), 3), cb.index_of(pos.in(k + 1), 3)};
    for (int a : cf.chain) {
      Track& t = spline_.rotation[a];
      if (model_.links[a].joint == JointType::Fixed) {
        double q[4];
        spline_.evaluate(t, f, q);
        cf.rot.push_back({-1, -1, -1, -1});
        cf.fixed_q.emplace_back(q[0], q[1], q[2], q[3]);
      } else {
        cf.rot.push_back({cb.index_of(t.value[k].data(), 4), cb.index_of(t.out(k), 4),
                          cb.index_of(t.value[k + 1].data(), 4), cb.index_of(t.in(k + 1), 4)});
        cf.fixed_q.emplace_back(Eigen::Vector4d::Zero());
      }
    }
    return cf;
  }
  // Joint refinement (joint_iterations > 0): every link's spline at once, each point's pixel a
  // function of its whole chain from the root, on the point tracks, the frame-to-frame flow and
  // the keyframes' appearance, with the torque, depth and norm terms of the level pass.
  json solve_joint() {
    const Clock::time_point t0 = Clock::now();
    check_cancel();
    compute_views();
    ceres::Problem problem;
    std::vector<ceres::ResidualBlockId> track_ids, flow_ids, anchor_ids, torque_ids, depth_ids,
        norm_ids, pose_ids, still_ids, floor_ids, pull_ids;
    const double point_weight = 1.0 / std::max(1, s_.points_per_link);
    const double to_full = shot_.camera.fx / camera_.fx;
    const int frames = end_ - begin_ + 1;
    // Visibility and pixel of every point at every frame (current pose).
    std::vector<std::vector<char>> visible(frames, std::vector<char>(point_offset_.back(), 0));
    std::vector<std::vector<Eigen::Vector2d>> pixel(
        frames, std::vector<Eigen::Vector2d>(point_offset_.back()));
    for (int fi = 0; fi < frames; ++fi) {
      const FrameView& v = views_[fi];
      for (int d = 0; d < model_.size(); ++d) {
        for (int i = 0; i < static_cast<int>(points_[d].size()); ++i) {
          double u, vv;
          if (!point_visible(model_, camera_, v.kin, v.ids, d, points_[d][i], s_.min_facing, 2.0,
                             &u, &vv))
            continue;
          visible[fi][point_offset_[d] + i] = 1;
          pixel[fi][point_offset_[d] + i] = Eigen::Vector2d(u, vv);
        }
      }
    }
    // Links in view between two keys but hidden at both: no track reaches them there (the report's
    // unseen_at_keys).
    if (s_.tracks > 0) {
      std::vector<std::string> names;
      std::vector<std::vector<int>> shown(model_.size(), std::vector<int>(frames, 0));
      for (int d = 0; d < model_.size(); ++d) {
        names.push_back(model_.links[d].name);
        for (int fi = 0; fi < frames; ++fi)
          for (int i = 0; i < static_cast<int>(points_[d].size()); ++i)
            shown[d][fi] += visible[fi][point_offset_[d] + i];
      }
      unseen_ = unseen_at_keys(names, shown, begin_, key_frames_);
      unseen_known_ = true;
    }
    const std::vector<std::pair<int, std::array<double, 2>>> ends = floor_ends();
    std::vector<char> on_floor(model_.size(), 0);
    for (const auto& end : ends) on_floor[end.first] = 1;
    const BackgroundPull* pull = nullptr;
    // The links the pull holds: the arms, neck and head (not the legs, whose shadows are
    // foreground too, nor the root and trunk), or every link with background_pull_legs.
    std::vector<char> pulled(model_.size(), 0);
    if (s_.background_pull > 0) {
      pull = &background_pull_masks();
      for (int l = 0; l < model_.size(); ++l)
        pulled[l] = s_.background_pull_legs ||
                    (model_.links[l].parent >= 0 && !carries_floor_end(l) && !is_trunk(l));
    }
    for (int f = begin_; f <= end_; ++f) {
      check_cancel();
      const int fb = f - begin_;
      const bool key = std::binary_search(key_frames_.begin(), key_frames_.end(), f);
      // Full-resolution px: background_pull_min and _reach times the person's height.
      PullFrame pf;
      double pull_min = 0, pull_reach = 0;
      if (s_.background_pull > 0 && !key) {
        const std::array<double, 4> box =
            image_box(views_[fb].kin, {1e9, 1e9, -1e9, -1e9}, &shot_.camera);
        const double height = std::max(0.0, box[3] - box[1]);
        pull_min = s_.background_pull_min * height;
        pull_reach = s_.background_pull_reach * height;
        pf = pull_frame(*pull, fb);
      }
      for (int d = 0; d < model_.size(); ++d) {
        // The link's track and flow residuals at this frame, one residual block each.
        std::vector<ChainPixelItem> track_items, flow_items, pull_items;
        for (int i = 0; i < static_cast<int>(points_[d].size()); ++i) {
          const int pi = point_offset_[d] + i;
          const Eigen::Vector3d& point = points_[d][i].rest;
          // Background pull: a point over trusted background, between pull_min and pull_reach
          // from the nearest uncovered foreground pixel, is pulled to that pixel.
          if (pulled[d] && !key && visible[fb][pi]) {
            const Eigen::Vector2d m =
                pixel_in(camera_, pull->camera, pixel[fb][pi].x(), pixel[fb][pi].y());
            const int x = static_cast<int>(std::lround(m.x())),
                      y = static_cast<int>(std::lround(m.y()));
            const cv::Mat& fg = pull->foreground[fb];
            if (x >= 0 && y >= 0 && x < fg.cols && y < fg.rows && !fg.at<unsigned char>(y, x) &&
                pull->trusted.at<unsigned char>(y, x)) {
              const double distance =
                  pf.distance.at<float>(y, x) * shot_.camera.fx / pull->camera.fx;
              const int label = pf.label.at<int>(y, x);
              if (distance >= pull_min && distance <= pull_reach && label > 0 &&
                  label < static_cast<int>(pf.at.size())) {
                const cv::Point q = pf.at[label];
                pull_items.push_back({point, pixel_in(pull->camera, camera_, q.x, q.y),
                                      s_.background_pull * point_weight});
              }
            }
          }
          if (s_.tracks > 0 && !key && !tracks_.empty()) {
            for (const TrackTarget& t : tracks_[fb][pi]) {
              if (t.steps < 0) continue;
              const Eigen::Vector2d target = pixel_in(track_camera_, camera_, t.u, t.v);
              const double weight = s_.tracks * point_weight / (1.0 + t.steps / s_.track_halflife);
              track_items.push_back({point, target, weight});
            }
          }
          // Still points: where a track stands still in the image between f and f + 1.
          if (s_.still > 0 && f < end_ && !tracks_.empty() &&
              (!s_.still_floor_only || on_floor[d])) {
            for (int slot = 0; slot < 2; ++slot) {
              const TrackTarget& t0 = tracks_[fb][pi][slot];
              const TrackTarget& t1 = tracks_[fb + 1][pi][slot];
              if (t0.steps < 0 || t1.steps < 0) continue;
              // The track's image motion as a speed at the point's depth (m/frame).
              const Kinematics& k0 = views_[fb].kin;
              const double depth =
                  camera_.to_camera(Eigen::Vector3d(k0.joint[d] + k0.rotation[d] * point)).z();
              const double moved =
                  std::hypot(t1.u - t0.u, t1.v - t0.v) * std::max(depth, 0.1) / track_camera_.fx;
              const double w = std::exp(-moved * moved / (s_.still_speed * s_.still_speed));
              if (w < 0.05) continue;
              // Only where the model agrees with the track at both frames: a track that slid
              // onto the background stands still while the person moves on.
              auto near = [&](int fi, const TrackTarget& t) {
                const Kinematics& kin = views_[fi].kin;
                const Eigen::Vector3d x = kin.joint[d] + kin.rotation[d] * point;
                double u, v, z;
                if (!track_camera_.project(x, &u, &v, &z)) return false;
                return std::hypot(u - t.u, v - t.v) * shot_.camera.fx / track_camera_.fx <
                       s_.still_reach;
              };
              if (!near(fb, t0) || !near(fb + 1, t1)) continue;
              ChainBlocks cb;
              ChainFrame fa = chain_frame(d, f, cb);
              ChainFrame fbn = chain_frame(d, f + 1, cb);
              still_ids.push_back(problem.AddResidualBlock(
                  new ChainStillCost(&model_, &camera_, std::move(fa), std::move(fbn), point,
                                     std::sqrt(s_.still * w * point_weight), cb.sizes),
                  nullptr, cb.blocks));
              break;  // one slot is enough
            }
          }
          if (s_.flow > 0 && f < end_ && !pair_flows_.empty() && visible[fb][pi]) {
            const Eigen::Vector2d pt =
                pixel_in(camera_, track_camera_, pixel[fb][pi].x(), pixel[fb][pi].y());
            Eigen::Vector2d dd;
            if (pair_flows_[fb].at(pt, 4 * s_.track_consistency, &dd)) {
              dd /= track_camera_.fx / camera_.fx;
              flow_items.push_back({point, dd, s_.flow * point_weight});
            }
          }
          if (s_.joint_anchor && s_.anchor > 0 && visible[fb][pi]) {
            for (const auto& [kf, w] : anchors_of(f)) {
              const int fk = kf - begin_;
              if (w <= 0 || !visible[fk][pi]) continue;
              const double target = image(kf).sample(pixel[fk][pi].x(), pixel[fk][pi].y());
              ChainBlocks cb;
              ChainFrame cf = chain_frame(d, f, cb);
              anchor_ids.push_back(problem.AddResidualBlock(
                  new ChainAnchorCost(&model_, &camera_, std::move(cf), point, &image(f), target,
                                      cb.sizes),
                  new ceres::ScaledLoss(new ceres::TukeyLoss(s_.tukey_sigma),
                                        s_.anchor * w * point_weight, ceres::TAKE_OWNERSHIP),
                  cb.blocks));
            }
          }
        }
        // Pixel targets at this frame (the tracks', the background pull's): one block.
        auto add_targets = [&](std::vector<ChainPixelItem>& items,
                               std::vector<ceres::ResidualBlockId>& ids) {
          if (items.empty()) return;
          ChainBlocks cb;
          ChainFrame cf = chain_frame(d, f, cb);
          ids.push_back(problem.AddResidualBlock(
              new ChainPixelGroupCost(&model_, &camera_, std::move(cf), nullptr, std::move(items),
                                      to_full, s_.track_sigma, cb.sizes),
              nullptr, cb.blocks));
        };
        add_targets(track_items, track_ids);
        add_targets(pull_items, pull_ids);
        if (!flow_items.empty()) {
          ChainBlocks cb;
          ChainFrame fa = chain_frame(d, f, cb);
          ChainFrame fbn = chain_frame(d, f + 1, cb);
          flow_ids.push_back(problem.AddResidualBlock(
              new ChainPixelGroupCost(&model_, &camera_, std::move(fa), &fbn, std::move(flow_items),
                                      to_full, s_.flow_sigma, cb.sizes),
              nullptr, cb.blocks));
        }
      }
    }
    // Floor: a leaf link that reaches the floor at some keyframe (a foot, a hand on the ground)
    // has the lower of its ends pulled to the lowest height that end reaches at the keys, when
    // within floor_reach of it (Tukey: a raised foot is left alone); that moves it along its ray,
    // the direction the footage does not see.
    if (s_.floor > 0) {
      for (const auto& [c, low] : ends) {
        for (int f = begin_; f <= end_; ++f) {
          if (std::binary_search(key_frames_.begin(), key_frames_.end(), f)) continue;
          // The end nearer its lowest keyframe height at the current pose (a heel that lifts
          // leaves the toes down).
          const Kinematics& kin = views_[f - begin_].kin;
          const int e = kin.tip[c].z() - low[1] < kin.joint[c].z() - low[0] ? 1 : 0;
          const Eigen::Vector3d point = e ? model_.links[c].tip : Eigen::Vector3d::Zero();
          ChainBlocks cb;
          ChainFrame cf = chain_frame(c, f, cb);
          floor_ids.push_back(problem.AddResidualBlock(
              new ChainHeightCost(&model_, &camera_, std::move(cf), point, low[e], 1.0, cb.sizes),
              new ceres::ScaledLoss(new ceres::TukeyLoss(s_.floor_reach), s_.floor,
                                    ceres::TAKE_OWNERSHIP),
              cb.blocks));
        }
      }
    }
    for (int l = 0; l < model_.size(); ++l) {
      if (model_.links[l].joint == JointType::Fixed) continue;
      add_torque(problem, l, torque_ids);
      add_depth_prior(problem, l, depth_ids);
      add_pose_prior(problem, l, pose_ids);
      add_norms_and_keys(problem, l, norm_ids);
    }
    json rep = {{"joint", true}};
    const Terms terms = {{"tracks", &track_ids},  {"flow", &flow_ids},
                         {"anchor", &anchor_ids}, {"still", &still_ids},
                         {"floor", &floor_ids},   {"torque", &torque_ids},
                         {"depth", &depth_ids},   {"pose", &pose_ids},
                         {"norm", &norm_ids},     {"background_pull", &pull_ids}};
    rep["residuals"] = residual_counts(problem, terms);
    auto term_costs = [&]() { return costs_of(problem, terms); };
    rep["initial"] = term_costs();
    if (track_ids.empty() && flow_ids.empty() && still_ids.empty() && anchor_ids.empty() &&
        pull_ids.empty()) {
      // Nothing from the footage to refine against (image terms off): the priors alone would
      // only pull the motion away from what the level pass fitted.
      rep["final"] = rep["initial"];
      rep["iterations"] = 0;
      rep["termination"] = "skipped: no image terms";
      rep["seconds"] = seconds_since(t0);
      done_units_ += s_.joint_iterations + 1;
      return rep;
    }
    run_problem(problem, s_.joint_iterations, -1, -1, -1, term_costs, t0, rep);
    return rep;
  }

  json solve_level(int pyramid, int sweep, int r) {
    const Clock::time_point t0 = Clock::now();
    check_cancel();
    compute_views();
    ceres::Problem problem;
    std::vector<ceres::ResidualBlockId> photo_ids, anchor_ids, torque_ids, norm_ids, depth_ids,
        foreground_ids, track_ids, flow_ids, silhouette_ids, pose_ids;
    const double point_weight = 1.0 / std::max(1, s_.points_per_link);
    const double margin = 2.0;
    const int frames = end_ - begin_ + 1;
    const std::vector<std::vector<Uncovered>> uncovered = uncovered_pixels();

    for (int l : levels_[r]) {
      const Link& link = model_.links[l];
      const bool root = link.parent < 0;
      const auto carried = carried_points(l);
      // Visibility and the point in l's frame, per frame.
      std::vector<std::vector<char>> visible(frames, std::vector<char>(carried.size(), 0));
      std::vector<std::vector<Eigen::Vector3d>> local(frames,
                                                      std::vector<Eigen::Vector3d>(carried.size()));
      std::vector<std::vector<Eigen::Vector2d>> pixel(frames,
                                                      std::vector<Eigen::Vector2d>(carried.size()));
      for (int fi = 0; fi < frames; ++fi) {
        const FrameView& v = views_[fi];
        const Eigen::Matrix3d& Rl = v.kin.rotation[l];
        const Eigen::Vector3d& pl = v.kin.joint[l];
        for (size_t c = 0; c < carried.size(); ++c) {
          const auto [d, i] = carried[c];
          const Eigen::Vector3d x = v.kin.joint[d] + v.kin.rotation[d] * points_[d][i].rest;
          local[fi][c] = Rl.transpose() * (x - pl);
          double u, vv;
          if (!point_visible(model_, camera_, v.kin, v.ids, d, points_[d][i], s_.min_facing, margin,
                             &u, &vv))
            continue;
          visible[fi][c] = 1;
          pixel[fi][c] = Eigen::Vector2d(u, vv);
        }
      }
      auto base_at = [&](int fi) { return link_base_at(l, fi); };
      auto seg_at = [&](int k, int f) { return segment_at(k, f); };
      auto blocks_of = [&](int k) { return link_blocks(l, k); };
      auto add_photo = [&](ceres::CostFunction* cost, double weight, const std::vector<double*>& b,
                           std::vector<ceres::ResidualBlockId>& ids) {
        ceres::LossFunction* loss = new ceres::ScaledLoss(new ceres::TukeyLoss(s_.tukey_sigma),
                                                          weight, ceres::TAKE_OWNERSHIP);
        ids.push_back(problem.AddResidualBlock(cost, loss, b));
      };

      // Brightness constancy between consecutive frames.
      if (s_.beta > 0) {
        for (int f = begin_ + 1; f <= end_; ++f) {
          const int fa = f - 1 - begin_, fb = f - begin_;
          const int k = spline_.segment(f - 1);
          const auto b = blocks_of(k);
          for (size_t c = 0; c < carried.size(); ++c) {
            if (!visible[fa][c] || !visible[fb][c]) continue;
            add_photo(posed_link_cost<1, PairPhotometricTerm>(
                          link, local[fa][c], local[fb][c], base_at(fa), base_at(fb),
                          seg_at(k, f - 1), seg_at(k, f), &camera_, &image(f - 1), &image(f)),
                      s_.beta * point_weight, b, photo_ids);
          }
        }
      }
      // Model points belong on the person, not on the background: residual 1 - foreground.
      if (s_.foreground > 0) {
        for (int f = begin_; f <= end_; ++f) {
          if (std::binary_search(key_frames_.begin(), key_frames_.end(), f)) continue;
          const int fb = f - begin_;
          const int k = spline_.segment(f);
          const auto b = blocks_of(k);
          for (size_t c = 0; c < carried.size(); ++c) {
            if (!visible[fb][c]) continue;
            ceres::CostFunction* cost = posed_link_cost<1, AnchorPhotometricTerm>(
                link, local[fb][c], base_at(fb), seg_at(k, f), &camera_, &foreground(f), 1.0);
            foreground_ids.push_back(problem.AddResidualBlock(
                cost,
                new ceres::ScaledLoss(nullptr, s_.foreground * point_weight, ceres::TAKE_OWNERSHIP),
                b));
          }
        }
      }
      // Frame-to-frame optical flow: the 2-D velocity of every visible point.
      if (s_.flow > 0 && !pair_flows_.empty()) {
        const double to_full = shot_.camera.fx / camera_.fx;
        const double to_track = track_camera_.fx / camera_.fx;
        for (int f = begin_ + 1; f <= end_; ++f) {
          const int fa = f - 1 - begin_, fb = f - begin_;
          const int k = spline_.segment(f - 1);
          const auto b = blocks_of(k);
          for (size_t c = 0; c < carried.size(); ++c) {
            if (!visible[fa][c]) continue;
            const Eigen::Vector2d pt =
                pixel_in(camera_, track_camera_, pixel[fa][c].x(), pixel[fa][c].y());
            Eigen::Vector2d d;
            if (!pair_flows_[fa].at(pt, 4 * s_.track_consistency, &d)) continue;
            d /= to_track;  // fitted-level pixels
            ceres::CostFunction* cost = posed_link_cost<2, PairFlowTerm>(
                link, local[fa][c], local[fb][c], base_at(fa), base_at(fb), seg_at(k, f - 1),
                seg_at(k, f), &camera_, d.x(), d.y(), to_full);
            ceres::LossFunction* loss =
                new ceres::ScaledLoss(new ceres::CauchyLoss(s_.flow_sigma), s_.flow * point_weight,
                                      ceres::TAKE_OWNERSHIP);
            flow_ids.push_back(problem.AddResidualBlock(cost, loss, b));
          }
        }
      }
      if (s_.silhouette > 0) {
        std::vector<char> carries(model_.size(), 0);
        for (int d = 0; d < model_.size(); ++d) {
          for (int a = d; a >= 0 && !carries[d]; a = model_.links[a].parent) {
            carries[d] = a == l;
            if (!s_.subtree_points) break;
          }
        }
        for (int f = begin_; f <= end_; ++f) {
          const int fb = f - begin_;
          if (uncovered[fb].empty()) continue;
          const int k = spline_.segment(f);
          const auto b = blocks_of(k);
          const FrameView& v = views_[fb];
          const Eigen::Matrix3d& Rl = v.kin.rotation[l];
          const Eigen::Vector3d& pl = v.kin.joint[l];
          for (const Uncovered& px : uncovered[fb]) {
            if (!carries[px.link]) continue;
            const Eigen::Vector3d ea = Rl.transpose() * (v.kin.joint[px.link] - pl);
            const Eigen::Vector3d eb = Rl.transpose() * (v.kin.tip[px.link] - pl);
            ceres::CostFunction* cost = posed_link_cost<1, SilhouetteTerm>(
                link, ea, eb, base_at(fb), seg_at(k, f), &camera_, px.u, px.v, px.radius);
            ceres::LossFunction* loss = new ceres::ScaledLoss(
                new ceres::CauchyLoss(s_.silhouette_sigma), s_.silhouette, ceres::TAKE_OWNERSHIP);
            silhouette_ids.push_back(problem.AddResidualBlock(cost, loss, b));
          }
        }
      }
      // Point tracks: the point's pixel against where the flow carried it from a keyframe.
      if (s_.tracks > 0 && !tracks_.empty()) {
        const double to_full = shot_.camera.fx / camera_.fx;  // fitted-level px -> full px
        for (int f = begin_; f <= end_; ++f) {
          if (std::binary_search(key_frames_.begin(), key_frames_.end(), f)) continue;
          const int fb = f - begin_;
          const int k = spline_.segment(f);
          const auto b = blocks_of(k);
          for (size_t c = 0; c < carried.size(); ++c) {
            // Not gated by visibility at the current pose: the track was checked by the flow
            // both ways, and a wrong pose must not hide the points that would correct it.
            const auto [d, i] = carried[c];
            for (const TrackTarget& t : tracks_[fb][point_offset_[d] + i]) {
              if (t.steps < 0) continue;
              const Eigen::Vector2d target = pixel_in(track_camera_, camera_, t.u, t.v);
              const double weight = s_.tracks * point_weight / (1.0 + t.steps / s_.track_halflife);
              ceres::CostFunction* cost =
                  posed_link_cost<2, TrackTerm>(link, local[fb][c], base_at(fb), seg_at(k, f),
                                                &camera_, target.x(), target.y(), to_full);
              ceres::LossFunction* loss = new ceres::ScaledLoss(
                  new ceres::CauchyLoss(s_.track_sigma), weight, ceres::TAKE_OWNERSHIP);
              track_ids.push_back(problem.AddResidualBlock(cost, loss, b));
            }
          }
        }
      }
      // Appearance tied to the nearest keyframes' images.
      if (s_.anchor > 0) {
        for (int f = begin_; f <= end_; ++f) {
          const int fb = f - begin_;
          const int k = spline_.segment(f);
          const auto b = blocks_of(k);
          for (const auto& [key, w] : anchors_of(f)) {
            if (w <= 0) continue;
            const int fk = key - begin_;
            for (size_t c = 0; c < carried.size(); ++c) {
              if (!visible[fk][c] || !visible[fb][c]) continue;
              const double target = image(key).sample(pixel[fk][c].x(), pixel[fk][c].y());
              add_photo(
                  posed_link_cost<1, AnchorPhotometricTerm>(
                      link, local[fb][c], base_at(fb), seg_at(k, f), &camera_, &image(f), target),
                  s_.anchor * w * point_weight, b, anchor_ids);
            }
          }
        }
      }
      add_torque(problem, l, torque_ids);
      add_depth_prior(problem, l, depth_ids);
      add_pose_prior(problem, l, pose_ids);
      add_norms_and_keys(problem, l, norm_ids);
    }

    json rep = {{"pyramid", pyramid}, {"sweep", sweep}, {"level", r}};
    json names = json::array();
    for (int l : levels_[r]) names.push_back(model_.links[l].name);
    rep["links"] = names;
    const Terms terms = {{"photometric", &photo_ids},     {"foreground", &foreground_ids},
                         {"anchor", &anchor_ids},         {"torque", &torque_ids},
                         {"tracks", &track_ids},          {"flow", &flow_ids},
                         {"silhouette", &silhouette_ids}, {"pose", &pose_ids},
                         {"depth", &depth_ids},           {"norm", &norm_ids}};
    rep["residuals"] = residual_counts(problem, terms);
    auto term_costs = [&]() { return costs_of(problem, terms); };
    if (problem.NumResidualBlocks() == 0) {
      rep["iterations"] = 0;
      rep["initial"] = rep["final"] = json{{"total", 0.0}};
      rep["seconds"] = seconds_since(t0);
      done_units_ += s_.max_iterations + 1;
      return rep;
    }
    rep["initial"] = term_costs();

    run_problem(problem, s_.max_iterations, pyramid, sweep, r, term_costs, t0, rep);
    return rep;
  }

  // Mean |delta intensity| of the visible surface points between f and its neighbour.
  double frame_error(int f) const {
    const int g = f > begin_ ? f - 1 : f + 1;
    if (g < begin_ || g > end_) return std::numeric_limits<double>::quiet_NaN();
    const FrameView& vf = views_[f - begin_];
    const FrameView& vg = views_[g - begin_];
    double sum = 0;
    int n = 0;
    for (int l = 0; l < model_.size(); ++l) {
      for (const SurfacePoint& p : points_[l]) {
        double uf, vf_, ug, vg_;
        if (!point_visible(model_, camera_, vf.kin, vf.ids, l, p, s_.min_facing, 2.0, &uf, &vf_))
          continue;
        if (!point_visible(model_, camera_, vg.kin, vg.ids, l, p, s_.min_facing, 2.0, &ug, &vg_))
          continue;
        sum += std::abs(image(f).sample(uf, vf_) - image(g).sample(ug, vg_));
        ++n;
      }
    }
    return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
  }

  const Shot& shot_;
  const Model& model_;
  SolverSettings s_;
  SolveOptions opt_;
  int begin_ = 0, end_ = 0;
  std::vector<int> key_frames_;
  Spline spline_;
  std::vector<std::vector<SurfacePoint>> points_;
  std::vector<std::vector<int>> levels_;
  Footage footage_;
  Camera camera_;
  std::vector<std::unique_ptr<ImageSampler>> images_;
  std::vector<cv::Mat> masks_;  // foreground mask per frame (silhouette > 0), CV_8U
  std::vector<std::unique_ptr<ImageSampler>> foreground_;  // foreground likelihood per frame
  std::vector<FrameView> views_;
  std::vector<TorqueScale> torque_scales_;
  std::vector<TorqueModel> torque_models_;
  std::vector<int> pyramid_;              // the levels fitted, coarse to fine
  std::vector<Kinematics> initial_kin_;   // the keyframe spline's, for the depth prior
  Camera track_camera_;                   // the camera of the flow's pyramid level
  std::vector<int> track_finest_scales_;  // DIS's finest scale per stretch between stops
  int tracks_dropped_at_keys_ = 0;        // by track_key_check, in the last tracking pass
  std::vector<UnseenAtKeys> unseen_;      // at the last joint refinement's start, if known
  bool unseen_known_ = false;
  std::vector<int> point_offset_;  // first index of each link's points in tracks_
  std::vector<std::vector<std::array<TrackTarget, 2>>> tracks_;  // [frame][point][slot]
  // Flow of pair (i, i + 1) (flow > 0): forward and backward, quarter size, in track-level
  // pixels, over the box rect (track-level pixels).
  struct PairFlow {
    cv::Rect rect;
    cv::Mat forward, backward;
    // The displacement at track-level pixel p when the two flows agree within `tolerance`.
    bool at(const Eigen::Vector2d& p, double tolerance, Eigen::Vector2d* d) const {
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
  };
  std::vector<PairFlow> pair_flows_;
  int total_units_ = 1, done_units_ = 0;
};

}  // namespace

Motion solve_motion(const Shot& shot, const SolverSettings& settings, const SolveOptions& options) {
  MotionSolver solver(shot, settings, options);
  return solver.run();
}

}  // namespace kagami
