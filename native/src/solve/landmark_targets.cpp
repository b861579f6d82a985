#include "solve/landmark_targets.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kagami {

namespace {

// Joint: the link's joint; Tip: its far end; Middle: half way; Socket: the link's joint as a
// point of its parent (a shoulder or hip landmark is on the trunk, not on the limb).
enum class At { Joint, Tip, Middle, Socket };
struct Candidate {
  const char* link;
  At at;
};
// A landmark of the person's left side, its right twin, and the rig points it may stand for,
// best first (a body without hands puts the wrist at the forearm's far end). The fingers are
// left out: the network places them worst and the rig's hand is one cylinder.
struct Rule {
  int left, right;  // right == left for a point on the middle line
  std::vector<Candidate> left_points, right_points;
};

const std::vector<Rule>& rules() {
  static const std::vector<Rule> r = {
      {0, 0, {{"head", At::Middle}}, {{"head", At::Middle}}},
      {2, 5, {{"head", At::Middle}}, {{"head", At::Middle}}},
      {7, 8, {{"head", At::Middle}}, {{"head", At::Middle}}},
      {11, 12, {{"upperarm_l", At::Socket}}, {{"upperarm_r", At::Socket}}},
      {13, 14, {{"forearm_l", At::Joint}, {"upperarm_l", At::Tip}},
       {{"forearm_r", At::Joint}, {"upperarm_r", At::Tip}}},
      {15, 16, {{"hand_l", At::Joint}, {"forearm_l", At::Tip}},
       {{"hand_r", At::Joint}, {"forearm_r", At::Tip}}},
      {23, 24, {{"thigh_l", At::Socket}}, {{"thigh_r", At::Socket}}},
      {25, 26, {{"shin_l", At::Joint}, {"thigh_l", At::Tip}},
       {{"shin_r", At::Joint}, {"thigh_r", At::Tip}}},
      {27, 28, {{"foot_l", At::Joint}, {"shin_l", At::Tip}},
       {{"foot_r", At::Joint}, {"shin_r", At::Tip}}},
      {29, 30, {{"foot_l", At::Joint}, {"shin_l", At::Tip}},
       {{"foot_r", At::Joint}, {"shin_r", At::Tip}}},
      {31, 32, {{"foot_l", At::Tip}}, {{"foot_r", At::Tip}}},
  };
  return r;
}

// The side groups whose labels the network swaps together: arms, legs, the head's paired points.
const std::vector<std::vector<int>>& left_groups() {
  static const std::vector<std::vector<int>> g = {{11, 13, 15}, {23, 25, 27, 29, 31}, {2, 7}};
  return g;
}

bool find_point(const Model& model, const std::vector<Candidate>& candidates, int* link,
                Eigen::Vector3d* base) {
  for (const Candidate& c : candidates) {
    const int l = model.find(c.link);
    if (l < 0) continue;
    const Link& k = model.links[l];
    if (c.at == At::Socket) {
      if (k.parent < 0) continue;
      *link = k.parent;
      *base = k.offset;  // link frames are world axes at rest
      return true;
    }
    *link = l;
    *base = c.at == At::Joint ? Eigen::Vector3d::Zero() : c.at == At::Tip ? k.tip : 0.5 * k.tip;
    return true;
  }
  return false;
}

// The shoulders, hips and the face's points: landmarks of the trunk and head.
bool trunk_landmark(int landmark) {
  return landmark <= 10 || landmark == 11 || landmark == 12 || landmark == 23 || landmark == 24;
}

// Unit direction of the ray through pixel (u, v), in world coordinates.
Eigen::Vector3d ray_direction(const Camera& camera, double u, double v) {
  const Eigen::Vector3d c((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
  return (camera.world_to_camera.topLeftCorner<3, 3>().transpose() * c).normalized();
}

double image_height(const Camera& camera, const Kinematics& kin) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t l = 0; l < kin.joint.size(); ++l)
    for (const Eigen::Vector3d* p : {&kin.joint[l], &kin.tip[l]}) {
      double u, v;
      if (!camera.project(*p, &u, &v)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  return hi > lo ? hi - lo : 0.0;
}

// Everything one call of landmark_targets works on.
struct Work {
  const Model& model;
  const Camera& camera;
  const std::vector<LandmarkBinding>& bindings;
  const std::vector<Kinematics>& spline;
  const LandmarkTargetOptions& options;
  std::vector<int> binding_of;  // per landmark, index into bindings or -1
  // Per frame index and binding: the landmark after the swap check (-1: none used).
  std::vector<std::vector<int>> source;
  // Per key frame index and binding: the offset in the link's frame (NaN: not measured).
  std::vector<std::vector<Eigen::Vector3d>> offset;
};

double usable(const LandmarkObservation& f, int i, const LandmarkTargetOptions& o) {
  const double w = f.visibility[i] * f.presence[i];
  return f.found && f.score >= o.min_score && w >= o.min_visibility && std::isfinite(f.pixel[i].x()) &&
                 std::isfinite(f.pixel[i].y())
             ? w
             : 0.0;
}

bool predicted_pixel(const Work& w, int fi, int b, const Eigen::Vector3d& offset, double* u,
                     double* v) {
  const LandmarkBinding& bd = w.bindings[b];
  return w.camera.project(binding_point(w.spline[fi], bd.link, bd.base + offset), u, v);
}

double capped_distance(const Work& w, int fi, int b, const LandmarkObservation& f, int i,
                       const Eigen::Vector3d& offset, double cap) {
  double u, v;
  if (usable(f, i, w.options) <= 0 || !predicted_pixel(w, fi, b, offset, &u, &v)) return -1;
  return std::min(cap, (f.pixel[i] - Eigen::Vector2d(u, v)).norm());
}

// Decides, per side group, whether frame fi's labels are swapped against the prediction, and
// fills w.source[fi]; counts the swaps.
void assign_sides(Work& w, int fi, const LandmarkObservation& f, const Eigen::Vector3d* offsets,
                  double cap, int* swaps) {
  std::vector<int>& src = w.source[fi];
  src.assign(w.bindings.size(), -1);
  for (size_t b = 0; b < w.bindings.size(); ++b) src[b] = w.bindings[b].landmark;
  for (const std::vector<int>& group : left_groups()) {
    double direct = 0, swapped = 0;
    int pairs = 0;
    for (int left : group) {
      const int bl = w.binding_of[left];
      if (bl < 0 || w.bindings[bl].mirror < 0) continue;
      const int right = w.bindings[bl].mirror;
      const int br = w.binding_of[right];
      if (br < 0) continue;
      const double dl = capped_distance(w, fi, bl, f, left, offsets[bl], cap);
      const double dr = capped_distance(w, fi, br, f, right, offsets[br], cap);
      const double sl = capped_distance(w, fi, bl, f, right, offsets[bl], cap);
      const double sr = capped_distance(w, fi, br, f, left, offsets[br], cap);
      if (dl < 0 || dr < 0 || sl < 0 || sr < 0) continue;
      direct += dl + dr;
      swapped += sl + sr;
      ++pairs;
    }
    if (pairs == 0 || !(swapped < w.options.swap_ratio * direct)) continue;
    ++*swaps;
    for (int left : group) {
      const int bl = w.binding_of[left];
      if (bl < 0 || w.bindings[bl].mirror < 0) continue;
      const int br = w.binding_of[w.bindings[bl].mirror];
      if (br < 0) continue;
      std::swap(src[bl], src[br]);
    }
  }
}

// At a key the pose is the artist's: the offset of each binding is the step from its rig point
// to the nearest point of its landmark's ray, in the link's frame, averaged over the key and the
// frames next to it (options.offset_frames each side, where the spline is still near the key's
// pose), so that one frame's network scatter is not taken for the offset.
void measure_offsets(Work& w, const std::vector<LandmarkObservation>& frames, int key, int* measured) {
  const Eigen::Vector3d centre = w.camera.position();
  const int F = static_cast<int>(w.source.size());
  for (size_t b = 0; b < w.bindings.size(); ++b) {
    const LandmarkBinding& bd = w.bindings[b];
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (int fi = std::max(0, key - w.options.offset_frames);
         fi <= std::min(F - 1, key + w.options.offset_frames); ++fi) {
      if (w.source[fi].empty()) continue;
      const LandmarkObservation& f = frames[fi];
      const int i = w.source[fi][b];
      if (i < 0 || usable(f, i, w.options) <= 0) continue;
      const Eigen::Vector3d p = binding_point(w.spline[fi], bd.link, bd.base);
      const Eigen::Vector3d dir = ray_direction(w.camera, f.pixel[i].x(), f.pixel[i].y());
      const Eigen::Vector3d q = centre + dir * dir.dot(p - centre);
      const Eigen::Vector3d d = q - p;
      if (!(d.norm() <= w.options.max_offset_m)) continue;
      sum += w.spline[fi].rotation[bd.link].transpose() * d;
      ++n;
    }
    if (n == 0) continue;
    w.offset[key][b] = sum / n;
    ++*measured;
  }
}

// The offset at frame fi: linear between the nearest keys that measured it, the nearest one
// beyond them, zero where none did.
Eigen::Vector3d offset_at(const Work& w, const std::vector<int>& keys, int fi, int b) {
  int before = -1, after = -1;
  for (int k : keys) {
    if (!std::isfinite(w.offset[k][b].x())) continue;
    if (k <= fi) before = k;
    if (k >= fi && after < 0) after = k;
  }
  if (before < 0 && after < 0) return Eigen::Vector3d::Zero();
  if (before < 0) return w.offset[after][b];
  if (after < 0 || after == before) return w.offset[before][b];
  const double t = double(fi - before) / double(after - before);
  return (1 - t) * w.offset[before][b] + t * w.offset[after][b];
}

}  // namespace

std::vector<LandmarkObservation> smoothed_landmarks(const std::vector<LandmarkObservation>& frames,
                                                   int half, const LandmarkTargetOptions& options) {
  std::vector<LandmarkObservation> out = frames;
  if (half <= 0) return out;
  const int F = static_cast<int>(frames.size());
  for (int fi = 0; fi < F; ++fi) {
    if (!frames[fi].found) continue;
    for (int i = 0; i < kLandmarkCount; ++i) {
      if (usable(frames[fi], i, options) <= 0) continue;
      // Weighted least squares of p(t) = a + b t, t = g - fi, over the window.
      double s0 = 0, s1 = 0, s2 = 0;
      Eigen::Vector2d m0 = Eigen::Vector2d::Zero(), m1 = Eigen::Vector2d::Zero();
      for (int g = std::max(0, fi - half); g <= std::min(F - 1, fi + half); ++g) {
        const double w = usable(frames[g], i, options);
        if (w <= 0) continue;
        const double t = g - fi;
        s0 += w;
        s1 += w * t;
        s2 += w * t * t;
        m0 += w * frames[g].pixel[i];
        m1 += w * t * frames[g].pixel[i];
      }
      const double det = s0 * s2 - s1 * s1;
      out[fi].pixel[i] = det > 1e-9 ? Eigen::Vector2d((s2 * m0 - s1 * m1) / det) : Eigen::Vector2d(m0 / s0);
    }
  }
  return out;
}

Eigen::Vector3d binding_point(const Kinematics& kin, int link, const Eigen::Vector3d& point) {
  return kin.joint[link] + kin.rotation[link] * point;
}

std::vector<LandmarkBinding> bind_landmarks(const Model& model, std::vector<std::string>* unbound) {
  std::vector<LandmarkBinding> out;
  for (const Rule& r : rules()) {
    LandmarkBinding left, right;
    const bool has_left = find_point(model, r.left_points, &left.link, &left.base);
    const bool has_right = r.right != r.left && find_point(model, r.right_points, &right.link, &right.base);
    if (!has_left && unbound)
      unbound->push_back(std::string(landmark_names()[r.left]) + ": the body has no link '" +
                         r.left_points.front().link + "'");
    if (r.right != r.left && !has_right && unbound)
      unbound->push_back(std::string(landmark_names()[r.right]) + ": the body has no link '" +
                         r.right_points.front().link + "'");
    left.landmark = r.left;
    right.landmark = r.right;
    const bool pair = has_left && has_right;
    left.mirror = pair ? r.right : -1;
    right.mirror = pair ? r.left : -1;
    if (has_left) out.push_back(left);
    if (has_right) out.push_back(right);
  }
  return out;
}

std::vector<std::vector<LandmarkTarget>> landmark_targets(
    const Model& model, const Camera& camera, const std::vector<LandmarkBinding>& bindings,
    const std::vector<Kinematics>& spline, const std::vector<char>& is_key,
    const std::vector<LandmarkObservation>& frames, const LandmarkTargetOptions& options,
    LandmarkTargetStats* stats) {
  const int F = static_cast<int>(std::min({spline.size(), is_key.size(), frames.size()}));
  const int B = static_cast<int>(bindings.size());
  const Eigen::Vector3d nan = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Work w{model, camera, bindings, spline, options, std::vector<int>(kLandmarkCount, -1),
         std::vector<std::vector<int>>(F), std::vector<std::vector<Eigen::Vector3d>>(F)};
  for (int b = 0; b < B; ++b) w.binding_of[bindings[b].landmark] = b;
  LandmarkTargetStats local;
  LandmarkTargetStats& st = stats ? *stats : local;
  st = LandmarkTargetStats{};
  const std::vector<Eigen::Vector3d> zero(B, Eigen::Vector3d::Zero());
  std::vector<int> keys;
  // The sides at and next to the keys, judged against the rig's points themselves (no offset
  // yet), then the offsets there.
  std::vector<char> near_key(F, 0);
  for (int fi = 0; fi < F; ++fi) {
    w.offset[fi].assign(B, nan);
    if (!is_key[fi]) continue;
    keys.push_back(fi);
    for (int g = std::max(0, fi - options.offset_frames); g <= std::min(F - 1, fi + options.offset_frames); ++g)
      near_key[g] = 1;
  }
  for (int fi = 0; fi < F; ++fi) {
    if (!near_key[fi]) continue;
    const double cap = options.outlier_share * image_height(camera, spline[fi]);
    int swaps = 0;
    assign_sides(w, fi, frames[fi], zero.data(), cap, &swaps);
    if (is_key[fi]) st.swapped_sides += swaps;
  }
  for (int k : keys) measure_offsets(w, frames, k, &st.key_offsets);
  std::vector<std::vector<LandmarkTarget>> out(F);
  std::vector<Eigen::Vector3d> offsets(B);
  for (int fi = 0; fi < F; ++fi) {
    const LandmarkObservation& f = frames[fi];
    for (int b = 0; b < B; ++b) offsets[b] = offset_at(w, keys, fi, b);
    const double height = image_height(camera, spline[fi]);
    const double cap = options.outlier_share * height;
    if (!is_key[fi]) assign_sides(w, fi, f, offsets.data(), cap, &st.swapped_sides);
    for (int b = 0; b < B; ++b) {
      const int i = w.source[fi][b];
      if (options.limbs_only && trunk_landmark(bindings[b].landmark)) continue;
      const double weight = i < 0 ? 0.0 : usable(f, i, options) * f.score;
      if (weight <= 0) continue;
      double u, v;
      if (!predicted_pixel(w, fi, b, offsets[b], &u, &v)) continue;
      if ((f.pixel[i] - Eigen::Vector2d(u, v)).norm() > cap) {
        ++st.outliers;
        continue;
      }
      LandmarkTarget t;
      t.landmark = bindings[b].landmark;
      t.link = bindings[b].link;
      t.point = bindings[b].base + offsets[b];
      t.u = f.pixel[i].x();
      t.v = f.pixel[i].y();
      t.weight = weight;
      t.height_px = height;
      out[fi].push_back(t);
    }
    if (!out[fi].empty()) ++st.frames_used;
  }
  return out;
}

}  // namespace kagami
