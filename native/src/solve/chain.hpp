// Costs of the joint refinement (solver setting joint_iterations): a surface point's pixel as a
// function of the spline segments of every link on its chain from the root, so that all links
// move together (the level-by-level pass holds a link's ancestors fixed and carries its
// descendants rigidly).
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/spline.hpp"
#include "solve/photometric.hpp"

namespace kagami {

// One frame of a chain root ... link: which parameter blocks of the cost hold each spline
// segment. pos: the root position segment (x0, dx0, x1, dx1); rot[j]: chain link j's rotation
// segment (p0, m0, p1, m1), or all -1 when the link's joint is fixed (its track does not move:
// fixed_q holds its value at the frame).
struct ChainFrame {
  std::vector<int> chain;  // link indices, root first
  SegmentAt seg;
  std::array<int, 4> pos{{-1, -1, -1, -1}};
  std::vector<std::array<int, 4>> rot;
  std::vector<Eigen::Vector4d> fixed_q;
};

// Adds parameter blocks to a cost's list without repeating one (frames of one segment share
// them); returns the block's index.
struct ChainBlocks {
  std::vector<double*> blocks;
  std::vector<int> sizes;
  int index_of(double* p, int size) {
    for (size_t i = 0; i < blocks.size(); ++i)
      if (blocks[i] == p) return static_cast<int>(i);
    blocks.push_back(p);
    sizes.push_back(size);
    return static_cast<int>(blocks.size()) - 1;
  }
};

// The pose of a chain at one frame, what every point on its last link shares: the Hermite
// weights of the frame in its segment, each link's local rotation (with its derivatives in the
// quaternion track value), world rotation and joint.
struct ChainPose {
  using J4 = ceres::Jet<double, 4>;
  double w[4] = {0, 0, 0, 0};
  std::vector<Eigen::Matrix3d> local, world;
  std::vector<Eigen::Matrix<J4, 3, 3>> local_jet;
  std::vector<Eigen::Vector3d> joint;
};

inline ChainPose chain_pose(const Model& model, const ChainFrame& cf, double const* const* params) {
  using J4 = ChainPose::J4;
  ChainPose p;
  const double h = cf.seg.t1 - cf.seg.t0, s = (cf.seg.frame - cf.seg.t0) / h;
  const double s2 = s * s, s3 = s2 * s;
  const double w[4] = {2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, -2 * s3 + 3 * s2, (s3 - s2) * h};
  std::copy(w, w + 4, p.w);
  const int n = static_cast<int>(cf.chain.size());
  p.local.resize(n), p.world.resize(n), p.local_jet.resize(n), p.joint.resize(n);
  for (int j = 0; j < n; ++j) {
    const Link& link = model.links[cf.chain[j]];
    if (cf.rot[j][0] < 0) {
      const Eigen::Vector4d& q = cf.fixed_q[j];
      p.local[j] = rotation_of(Eigen::Quaterniond(q(0), q(1), q(2), q(3)));
    } else {
      J4 q[4];
      for (int d = 0; d < 4; ++d) {
        double v = 0;
        for (int b = 0; b < 4; ++b) v += w[b] * params[cf.rot[j][b]][d];
        q[d] = J4(v, d);
      }
      p.local_jet[j] = track_rotation(link, q);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) p.local[j](r, c) = p.local_jet[j](r, c).a;
    }
    if (j == 0) {
      for (int d = 0; d < 3; ++d) {
        double v = 0;
        for (int b = 0; b < 4; ++b) v += w[b] * params[cf.pos[b]][d];
        p.joint[0](d) = v;
      }
      p.world[0] = p.local[0];
    } else {
      p.joint[j] = p.joint[j - 1] + p.world[j - 1] * link.offset;
      p.world[j] = p.world[j - 1] * p.local[j];
    }
  }
  return p;
}

// Camera-space position of `point` (in the frame of the chain's last link) on a posed chain, with
// its derivatives analytically down the chain (automatic differentiation would re-evaluate the
// whole chain once per 8 of its up to ~80 parameters; this evaluates it once): d(point)/d(block)
// is accumulated into jac[b] (3 x size of block b, row-major) for every block b the frame uses,
// when jac is not null.
inline Eigen::Vector3d chain_point_on(const Model& model, const Camera& camera,
                                      const ChainFrame& cf, const ChainPose& p,
                                      const Eigen::Vector3d& point,
                                      std::vector<std::vector<double>>* jac) {
  const int n = static_cast<int>(cf.chain.size());
  const Eigen::Matrix3d Rc = camera.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d tc = camera.world_to_camera.topRightCorner<3, 1>();
  const Eigen::Vector3d x = p.joint[n - 1] + p.world[n - 1] * point;
  if (jac) {
    // u_j: the point in link j's parent-side frame relative to its joint, before R_j:
    // x = joint_j + world_{j-1} R_j u_j.
    Eigen::Vector3d u = point;
    for (int j = n - 1; j >= 0; --j) {
      if (cf.rot[j][0] >= 0) {
        const Eigen::Matrix3d parent = j > 0 ? Eigen::Matrix3d(Rc * p.world[j - 1]) : Rc;
        Eigen::Matrix<double, 3, 4> dq;  // d(R_j u) / dq
        for (int r = 0; r < 3; ++r) {
          ChainPose::J4 e = p.local_jet[j](r, 0) * u(0) + p.local_jet[j](r, 1) * u(1) +
                            p.local_jet[j](r, 2) * u(2);
          for (int d = 0; d < 4; ++d) dq(r, d) = e.v[d];
        }
        const Eigen::Matrix<double, 3, 4> dc = parent * dq;
        for (int b = 0; b < 4; ++b) {
          std::vector<double>& out = (*jac)[cf.rot[j][b]];
          for (int r = 0; r < 3; ++r)
            for (int d = 0; d < 4; ++d) out[r * 4 + d] += p.w[b] * dc(r, d);
        }
      }
      if (j > 0) u = model.links[cf.chain[j]].offset + p.local[j] * u;
    }
    for (int b = 0; b < 4; ++b) {
      std::vector<double>& out = (*jac)[cf.pos[b]];
      for (int r = 0; r < 3; ++r)
        for (int d = 0; d < 3; ++d) out[r * 3 + d] += p.w[b] * Rc(r, d);
    }
  }
  return Rc * x + tc;
}

// The same for one point: the chain posed and the point placed on it.
inline Eigen::Vector3d chain_point_and_jacobian(const Model& model, const Camera& camera,
                                                const ChainFrame& cf, const Eigen::Vector3d& point,
                                                double const* const* params,
                                                std::vector<std::vector<double>>* jac) {
  return chain_point_on(model, camera, cf, chain_pose(model, cf, params), point, jac);
}

// Zeroed 3 x size buffers, one per parameter block, for chain_point_and_jacobian.
inline std::vector<std::vector<double>> chain_jacobian_buffers(const std::vector<int32_t>& sizes) {
  std::vector<std::vector<double>> out(sizes.size());
  for (size_t i = 0; i < sizes.size(); ++i) out[i].assign(3 * sizes[i], 0.0);
  return out;
}

// Pixel of camera point c and d(pixel)/dc; false when c is not in front of the camera.
inline bool chain_pixel(const Camera& camera, const Eigen::Vector3d& c, Eigen::Vector2d* px,
                        Eigen::Matrix<double, 2, 3>* d) {
  if (!(c(2) > 1e-6)) return false;
  const double iz = 1.0 / c(2);
  (*px) << camera.fx * c(0) * iz + camera.cx, camera.fy * c(1) * iz + camera.cy;
  *d << camera.fx * iz, 0, -camera.fx * c(0) * iz * iz, 0, camera.fy * iz,
      -camera.fy * c(1) * iz * iz;
  return true;
}

// The Jacobians of a scalar residual whose derivative with respect to the chain point (camera
// space) is `row`: row times each block's 3 x size point Jacobian from chain_point_and_jacobian.
inline void scalar_chain_jacobians(const Eigen::RowVector3d& row,
                                   const std::vector<std::vector<double>>& j,
                                   const std::vector<int32_t>& sizes, double** jacobians) {
  for (size_t b = 0; b < sizes.size(); ++b) {
    if (!jacobians[b]) continue;
    for (int k = 0; k < sizes[b]; ++k)
      jacobians[b][k] =
          row(0) * j[b][k] + row(1) * j[b][sizes[b] + k] + row(2) * j[b][2 * sizes[b] + k];
  }
}

// The chain costs' common part: the body, the camera, and one parameter block per size given.
class ChainCost : public ceres::CostFunction {
 protected:
  ChainCost(const Model* model, const Camera* camera, int residuals, const std::vector<int>& sizes)
      : model_(model), camera_(camera) {
    set_num_residuals(residuals);
    for (int size : sizes) mutable_parameter_block_sizes()->push_back(size);
  }
  const Model* model_;
  const Camera* camera_;
};

// One point of a ChainPixelGroupCost: the point (in its link's frame), its target (a track's
// pixel, or a flow's displacement) and its weight.
struct ChainPixelItem {
  Eigen::Vector3d point;
  Eigen::Vector2d target;
  double weight = 1;
  double dead_zone = 0;  // pixels (full size) around the target where the loss is flat
};

// Point tracks and frame-to-frame flow through the chain, with analytic Jacobians: many points of
// one link at one frame (tracks) or frame pair (flow) in one residual block, each under its own
// weighted Cauchy loss applied inside. Residual r' = sqrt(w rho(|r|^2)) r / |r| for r = scale *
// (pixel - target) (or scale * (pixel_b - pixel_a - target)), rho(s) = sigma^2 log(1 + s /
// sigma^2), so that 0.5 |r'|^2 is exactly the cost a ScaledLoss(CauchyLoss(sigma), w) gives the
// plain residual r, with the exact Jacobian of r'. The points share their parameter blocks, so
// Ceres forms the normal equations from one block per link and frame instead of one per point:
// far fewer, larger block products (the joint refinement's linear solves were mostly that).
// An item's dead zone R > 0 (pixels, after scaling) makes its loss flat near the target: the
// Cauchy loss sees r (1 - R / |r|) where |r| > R and nothing within it (a target known to R).
class ChainPixelGroupCost : public ChainCost {
 public:
  ChainPixelGroupCost(const Model* model, const Camera* camera, ChainFrame a, const ChainFrame* b,
                      std::vector<ChainPixelItem> items, double scale, double sigma,
                      const std::vector<int>& sizes)
      : ChainCost(model, camera, 2 * static_cast<int>(items.size()), sizes),
        a_(std::move(a)),
        two_(b != nullptr),
        items_(std::move(items)),
        scale_(scale),
        sigma2_(sigma * sigma) {
    if (b) b_ = *b;
  }
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const std::vector<int32_t>& sizes = parameter_block_sizes();
    std::vector<std::vector<double>> ja, jb;
    if (jacobians) {
      ja = chain_jacobian_buffers(sizes);
      if (two_) jb = ja;
    }
    // Every point shares the chain's pose at each frame: computed once per evaluation.
    const ChainPose pose_a = chain_pose(*model_, a_, params);
    const ChainPose pose_b = two_ ? chain_pose(*model_, b_, params) : ChainPose();
    for (size_t n = 0; n < items_.size(); ++n) {
      const ChainPixelItem& item = items_[n];
      if (jacobians && n > 0) {  // chain_point_on accumulates: zero them again
        for (std::vector<double>& buffer : ja) std::fill(buffer.begin(), buffer.end(), 0.0);
        for (std::vector<double>& buffer : jb) std::fill(buffer.begin(), buffer.end(), 0.0);
      }
      Eigen::Vector2d pa, pb;
      Eigen::Matrix<double, 2, 3> da, db = Eigen::Matrix<double, 2, 3>::Zero();
      if (!chain_pixel(
              *camera_,
              chain_point_on(*model_, *camera_, a_, pose_a, item.point, jacobians ? &ja : nullptr),
              &pa, &da))
        return false;
      Eigen::Vector2d r = pa - item.target;
      if (two_) {
        if (!chain_pixel(*camera_,
                         chain_point_on(*model_, *camera_, b_, pose_b, item.point,
                                        jacobians ? &jb : nullptr),
                         &pb, &db))
          return false;
        r = pb - pa - item.target;
      }
      r *= scale_;
      // The dead zone: r -> r (1 - R / |r|), d/dr = (1 - R / |r|) I + R r r^T / |r|^3.
      const Eigen::Vector2d e = r;
      const double en = e.norm();
      const double dead_zone = item.dead_zone;
      const bool flat = dead_zone > 0 && en <= dead_zone;
      const bool shrunk = dead_zone > 0 && !flat;
      if (flat) {
        residuals[2 * n] = residuals[2 * n + 1] = 0;
        if (!jacobians) continue;
        for (size_t i = 0; i < sizes.size(); ++i)
          if (jacobians[i])
            std::fill(jacobians[i] + 2 * n * sizes[i], jacobians[i] + (2 * n + 2) * sizes[i], 0.0);
        continue;
      }
      Eigen::Matrix2d shrink = Eigen::Matrix2d::Identity();
      if (shrunk) {
        r = e * (1 - dead_zone / en);
        shrink = (1 - dead_zone / en) * Eigen::Matrix2d::Identity() +
                 dead_zone / (en * en * en) * e * e.transpose();
      }
      // g(s) = sqrt(w rho(s) / s) and dg/ds, by their series near s = 0.
      const double sq = r.squaredNorm(), x = sq / sigma2_;
      double h, dh;  // h = rho(s) / s, dh = dh/ds
      if (x < 1e-4) {
        h = 1 - x / 2 + x * x / 3;
        dh = (-0.5 + 2 * x / 3) / sigma2_;
      } else {
        const double l = std::log1p(x);
        h = l / x;
        dh = (1 / (1 + x) - l / x) / sq;
      }
      const double g = std::sqrt(item.weight * h);
      const double dg = item.weight * dh / (2 * g);
      residuals[2 * n] = g * r(0);
      residuals[2 * n + 1] = g * r(1);
      if (!jacobians) continue;
      for (size_t i = 0; i < sizes.size(); ++i) {
        if (!jacobians[i]) continue;
        const int m = sizes[i];
        for (int k = 0; k < m; ++k) {
          double j[2];  // d r / d param k
          for (int row = 0; row < 2; ++row) {
            double v = 0;
            for (int c = 0; c < 3; ++c) {
              v += (two_ ? -da(row, c) : da(row, c)) * ja[i][c * m + k];
              if (two_) v += db(row, c) * jb[i][c * m + k];
            }
            j[row] = scale_ * v;
          }
          if (shrunk) {
            const Eigen::Vector2d js = shrink * Eigen::Vector2d(j[0], j[1]);
            j[0] = js(0);
            j[1] = js(1);
          }
          const double ds = 2 * (r(0) * j[0] + r(1) * j[1]);  // d |r|^2 / d param k
          for (int row = 0; row < 2; ++row)
            jacobians[i][(2 * n + row) * m + k] = g * j[row] + dg * ds * r(row);
        }
      }
    }
    return true;
  }

 private:
  ChainFrame a_, b_;
  bool two_;
  std::vector<ChainPixelItem> items_;
  double scale_, sigma2_;
};

// A point the footage shows standing still (its track does not move between two frames) does not
// move in space either: residual scale * (c_b - c_a), camera-space metres, frames a and b.
class ChainStillCost : public ChainCost {
 public:
  ChainStillCost(const Model* model, const Camera* camera, ChainFrame a, ChainFrame b,
                 const Eigen::Vector3d& point, double scale, const std::vector<int>& sizes)
      : ChainCost(model, camera, 3, sizes),
        a_(std::move(a)),
        b_(std::move(b)),
        point_(point),
        scale_(scale) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const std::vector<int32_t>& sizes = parameter_block_sizes();
    std::vector<std::vector<double>> ja, jb;
    if (jacobians) ja = jb = chain_jacobian_buffers(sizes);
    const Eigen::Vector3d ca =
        chain_point_and_jacobian(*model_, *camera_, a_, point_, params, jacobians ? &ja : nullptr);
    const Eigen::Vector3d cb =
        chain_point_and_jacobian(*model_, *camera_, b_, point_, params, jacobians ? &jb : nullptr);
    for (int r = 0; r < 3; ++r) residuals[r] = scale_ * (cb(r) - ca(r));
    if (!jacobians) return true;
    for (size_t i = 0; i < sizes.size(); ++i) {
      if (!jacobians[i]) continue;
      for (size_t k = 0; k < ja[i].size(); ++k) jacobians[i][k] = scale_ * (jb[i][k] - ja[i][k]);
    }
    return true;
  }

 private:
  ChainFrame a_, b_;
  Eigen::Vector3d point_;
  double scale_;
};

// The world height of a chain point against a target height: residual scale * (z - target), for
// the floor term (robust loss outside).
class ChainHeightCost : public ChainCost {
 public:
  ChainHeightCost(const Model* model, const Camera* camera, ChainFrame frame,
                  const Eigen::Vector3d& point, double target, double scale,
                  const std::vector<int>& sizes)
      : ChainCost(model, camera, 1, sizes),
        frame_(std::move(frame)),
        point_(point),
        target_(target),
        scale_(scale) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const std::vector<int32_t>& sizes = parameter_block_sizes();
    std::vector<std::vector<double>> j;
    if (jacobians) j = chain_jacobian_buffers(sizes);
    const Eigen::Vector3d c = chain_point_and_jacobian(*model_, *camera_, frame_, point_, params,
                                                       jacobians ? &j : nullptr);
    // world = Rc^T (c - tc): its height is the third column of Rc dotted with (c - tc).
    const Eigen::Vector3d up = camera_->world_to_camera.topLeftCorner<3, 3>().col(2);
    const Eigen::Vector3d tc = camera_->world_to_camera.topRightCorner<3, 1>();
    residuals[0] = scale_ * (up.dot(c - tc) - target_);
    if (jacobians) scalar_chain_jacobians(scale_ * up.transpose(), j, sizes, jacobians);
    return true;
  }

 private:
  ChainFrame frame_;
  Eigen::Vector3d point_;
  double target_, scale_;
};

// Brightness of the point at a frame against a target intensity (a keyframe's appearance; used
// when joint_anchor is set): residual i(pixel) - target, the image's gradient from its bicubic
// interpolation.
class ChainAnchorCost : public ChainCost {
 public:
  ChainAnchorCost(const Model* model, const Camera* camera, ChainFrame frame,
                  const Eigen::Vector3d& point, const ImageSampler* image, double target,
                  const std::vector<int>& sizes)
      : ChainCost(model, camera, 1, sizes),
        frame_(std::move(frame)),
        point_(point),
        image_(image),
        target_(target) {}
  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const std::vector<int32_t>& sizes = parameter_block_sizes();
    std::vector<std::vector<double>> j;
    if (jacobians) j = chain_jacobian_buffers(sizes);
    Eigen::Vector2d px;
    Eigen::Matrix<double, 2, 3> dpx;
    if (!chain_pixel(*camera_,
                     chain_point_and_jacobian(*model_, *camera_, frame_, point_, params,
                                              jacobians ? &j : nullptr),
                     &px, &dpx))
      return false;
    using J2 = ceres::Jet<double, 2>;
    const J2 i = image_->sample(J2(px(0), 0), J2(px(1), 1));
    residuals[0] = i.a - target_;
    if (!jacobians) return true;
    // d(intensity) / d(camera point)
    scalar_chain_jacobians(i.v.transpose() * dpx, j, sizes, jacobians);
    return true;
  }

 private:
  ChainFrame frame_;
  Eigen::Vector3d point_;
  const ImageSampler* image_;
  double target_;
};

}  // namespace kagami
