// The cost functors of the level-by-level pass (METHOD.md §4.4): each term written once, for a
// point of the link being solved, and posed by the root's or a non-root link's spline segment
// (RootPosing, LinkPosing); posed_cost wraps a term in the AutoDiffCostFunction of its posing.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <type_traits>
#include <utility>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/spline.hpp"
#include "solve/photometric.hpp"

namespace kagami {

// The root: its point is placed by the root's position segment (x0, dx0, x1, dx1: 3 each) and
// rotation segment (q0, dq0, q1, dq1: 4 each), then seen by the camera (its base).
struct RootPosing {
  template <class T>
  Eigen::Matrix<T, 3, 1> camera_point(const LinkBase& base, const SegmentAt& seg,
                                      const Eigen::Vector3d& point, const T* const* b) const {
    T p[3], q[4];
    hermite_segment(seg.t0, seg.t1, b[0], b[1], b[2], b[3], 3, seg.frame, p);
    hermite_segment(seg.t0, seg.t1, b[4], b[5], b[6], b[7], 4, seg.frame, q);
    const Eigen::Matrix<T, 3, 3> R = rotation_of(Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]));
    const Eigen::Matrix<T, 3, 1> world =
        Eigen::Matrix<T, 3, 1>(p[0], p[1], p[2]) + R * point.cast<T>();
    return detail::times(base.rotation, world) + base.translation.cast<T>();
  }
};

// A non-root link: its point (in the link's frame) is turned by the link's rotation segment
// (p0, m0, p1, m1: 4 each) and placed by its parent (the base, fixed while its level is solved).
struct LinkPosing {
  const Link* link;
  template <class T>
  Eigen::Matrix<T, 3, 1> camera_point(const LinkBase& base, const SegmentAt& seg,
                                      const Eigen::Vector3d& point, const T* const* b) const {
    T q[4];
    hermite_segment(seg.t0, seg.t1, b[0], b[1], b[2], b[3], 4, seg.frame, q);
    const Eigen::Matrix<T, 3, 1> local = track_rotation(*link, q) * point.cast<T>();
    return detail::times(base.rotation, local) + base.translation.cast<T>();
  }
};

// A point of the link being solved at one frame: the point in the link's frame (its own surface
// point, or a descendant's carried along rigidly while this level is solved), where the parent
// puts the link then, and the spline segment at that frame.
struct PosedPoint {
  Eigen::Vector3d point;
  LinkBase base;
  SegmentAt seg;

  static constexpr int kPixels = 1;
  // The point's pixel; false when it is not in front of the camera.
  template <class Posing, class T>
  bool pixel(const Posing& posing, const Camera& camera, const T* const* b, T* u, T* v) const {
    return detail::pixel_of(camera, posing.camera_point(base, seg, point, b), u, v);
  }
  template <class Posing, class T>
  bool pixels(const Posing& posing, const Camera& camera, const T* const* b, T* px) const {
    return pixel(posing, camera, b, &px[0], &px[1]);
  }
};

// Two posed points: one point at frames a and b, or two points (a capsule's ends) at one frame.
struct PosedPair {
  PosedPoint a, b;

  static constexpr int kPixels = 2;
  // Both pixels (a's, then b's); false when either is not in front of the camera.
  template <class Posing, class T>
  bool pixels(const Posing& posing, const Camera& camera, const T* const* blocks, T* px) const {
    return a.pixel(posing, camera, blocks, &px[0], &px[1]) &&
           b.pixel(posing, camera, blocks, &px[2], &px[3]);
  }
};

// A term on the pixels of a posed point or pair (`Where`: PosedPoint, PosedPair): `Rule` turns
// them (u, v for each) into the residuals.
template <class Posing, class Where, class Rule>
struct PixelTerm {
  Posing posing;
  Where at;
  const Camera* camera;
  Rule rule;

  template <class T>
  bool residuals(const T* const* b, T* residual) const {
    T px[2 * Where::kPixels];
    if (!at.pixels(posing, *camera, b, px)) return false;
    rule(px, residual);
    return true;
  }
};

// Brightness constancy between frames a and b (METHOD.md §4.4): residual i_b(u', v') - i_a(u, v)
// for one surface point.
struct PhotometricRule {
  const ImageSampler *image_a, *image_b;
  template <class T>
  void operator()(const T* px, T* residual) const {
    residual[0] = image_b->sample(px[2], px[3]) - image_a->sample(px[0], px[1]);
  }
};
template <class Posing>
using PairPhotometricTerm = PixelTerm<Posing, PosedPair, PhotometricRule>;

// The same tied to a fixed intensity: residual i(u, v) - target, target being the point's
// intensity in the nearest keyframe's image (the keyframe pose is the artist's, exact), which
// keeps the frame-to-frame term from drifting; with the foreground likelihood as the image and
// target 1, the foreground term.
struct AnchorRule {
  const ImageSampler* image;
  double target;
  template <class T>
  void operator()(const T* px, T* residual) const {
    residual[0] = image->sample(px[0], px[1]) - T(target);
  }
};
template <class Posing>
using AnchorPhotometricTerm = PixelTerm<Posing, PosedPoint, AnchorRule>;

// Point tracks from dense optical flow (chained from a keyframe, where the pose is exact): the
// surface point's pixel against its tracked pixel, residual scale * (proj - target) (2 values).
struct TrackRule {
  double target_u, target_v, scale;
  template <class T>
  void operator()(const T* px, T* residual) const {
    residual[0] = T(scale) * (px[0] - T(target_u));
    residual[1] = T(scale) * (px[1] - T(target_v));
  }
};
template <class Posing>
using TrackTerm = PixelTerm<Posing, PosedPoint, TrackRule>;

// Optical flow between consecutive frames as a 2-D velocity of a surface point: the track rule
// on the pair's displacement, residual scale * ((pixel_b - pixel_a) - flow), flow the
// displacement the dense flow gives at the point's pixel in frame a (2 values).
struct FlowRule {
  TrackRule displacement;
  template <class T>
  void operator()(const T* px, T* residual) const {
    const T moved[2] = {px[2] - px[0], px[3] - px[1]};
    displacement(moved, residual);
  }
};
template <class Posing>
using PairFlowTerm = PixelTerm<Posing, PosedPair, FlowRule>;

// The silhouette: a foreground pixel (pu, pv) that no link of the model covers pulls the nearest
// link's capsule over it. The capsule of a link (this one or a descendant carried rigidly) is
// the posed pair of its joint and tip in this link's frame at one frame; residual max(0, d -
// radius), d the pixel's distance to the projected axis, radius the capsule's projected radius
// there (from the pixel's assignment).
struct SilhouetteRule {
  double pu, pv, radius;
  template <class T>
  void operator()(const T* px, T* residual) const {
    const T &au = px[0], &av = px[1], &bu = px[2], &bv = px[3];
    const T eu = bu - au, ev = bv - av;
    const T len2 = eu * eu + ev * ev + T(1e-9);
    T t = ((T(pu) - au) * eu + (T(pv) - av) * ev) / len2;
    if (t < T(0)) t = T(0);
    if (t > T(1)) t = T(1);
    const T du = au + t * eu - T(pu), dv = av + t * ev - T(pv);
    const T d = sqrt(du * du + dv * dv + T(1e-6)) - T(radius);
    residual[0] = d > T(0) ? d : T(0);
  }
};
template <class Posing>
using SilhouetteTerm = PixelTerm<Posing, PosedPair, SilhouetteRule>;

// Monocular footage hardly sees depth: keeps a point of the link (its far end; for the root its
// joint too) at the camera depth it has in the keyframe spline, so that the image terms move
// what they can see. residual = weight * (z_camera - target_z).
template <class Posing>
struct DepthPriorTerm {
  Posing posing;
  PosedPoint at;
  double weight, target_z;

  template <class T>
  bool residuals(const T* const* b, T* residual) const {
    residual[0] = T(weight) * (posing.camera_point(at.base, at.seg, at.point, b)(2) - T(target_z));
    return true;
  }
};

// A term as a Ceres functor taking its posing's parameter blocks one by one.
template <class Term>
struct PosedFunctor {
  Term term;
  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    const T* const blocks[] = {p0, m0, p1, m1};
    return term.residuals(blocks, residual);
  }
  template <class T>
  bool operator()(const T* x0, const T* dx0, const T* x1, const T* dx1, const T* q0, const T* dq0,
                  const T* q1, const T* dq1, T* residual) const {
    const T* const blocks[] = {x0, dx0, x1, dx1, q0, dq0, q1, dq1};
    return term.residuals(blocks, residual);
  }
};

// The cost function of a term with `kResiduals` residuals: the root's blocks are its position
// segment (3 each) and rotation segment (4 each), a link's its rotation segment.
template <int kResiduals, class Term>
ceres::CostFunction* posed_cost(const Term& term) {
  if constexpr (std::is_same_v<decltype(Term::posing), RootPosing>) {
    return new ceres::AutoDiffCostFunction<PosedFunctor<Term>, kResiduals, 3, 3, 3, 3, 4, 4, 4, 4>(
        new PosedFunctor<Term>{term});
  } else {
    return new ceres::AutoDiffCostFunction<PosedFunctor<Term>, kResiduals, 4, 4, 4, 4>(
        new PosedFunctor<Term>{term});
  }
}

// The cost function of a term for `link`, posed as the root or as a non-root link; `fields` are
// the term's after its posing.
template <int kResiduals, template <class> class Term, class... Fields>
ceres::CostFunction* posed_link_cost(const Link& link, Fields&&... fields) {
  if (link.parent < 0)
    return posed_cost<kResiduals>(Term<RootPosing>{RootPosing{}, std::forward<Fields>(fields)...});
  return posed_cost<kResiduals>(
      Term<LinkPosing>{LinkPosing{&link}, std::forward<Fields>(fields)...});
}

// Keeps a free quaternion knot near unit length (the track is normalised on evaluation, so its
// scale is otherwise free): residual weight * (|q|^2 - 1).
struct QuaternionNormCost {
  double weight;
  template <class T>
  bool operator()(const T* q, T* residual) const {
    residual[0] = T(weight) * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - T(1));
    return true;
  }
};

// A joint's rotation kept near the directions its keyframes use (solver setting pose_prior): with
// v the vector part of the unit quaternion, residual[i] = weight_i * (v . axis_i - mean_i) for the
// two axes the keys use least (from their second-moment matrix, their spread giving weight_i).
// The keys' main direction is free: a knee may bend further than any key, not twist.
struct PosePriorCost {
  SegmentAt seg;
  Eigen::Vector3d axis[2];
  double mean[2], weight[2];

  template <class T>
  bool operator()(const T* p0, const T* m0, const T* p1, const T* m1, T* residual) const {
    T q[4];
    hermite_segment(seg.t0, seg.t1, p0, m0, p1, m1, 4, seg.frame, q);
    const T inv = T(1) / sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 2; ++i) {
      const T c = (q[1] * axis[i](0) + q[2] * axis[i](1) + q[3] * axis[i](2)) * inv;
      residual[i] = T(weight[i]) * (c - T(mean[i]));
    }
    return true;
  }
};

}  // namespace kagami
