// Recursive Newton-Euler inverse dynamics over the parent array (paper §3.2-3.3, METHOD.md) with
// a floating base, and the finite-difference state of paper eqs. 11-12 on the rotation group.
// Templated on the scalar (double, ceres::Jet); rnea allocates nothing per call.
#pragma once

#include <ceres/jet.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/pose.hpp"

namespace kagami {

// Workspace of rnea for one Model: every intermediate is allocated here, once.
// Quantities of link i are in its own frame, about its joint point.
template <class T>
struct DynamicsDataT {
  explicit DynamicsDataT(const Model& model);

  // Per link, constant (copied from the model once): mass, first moment h = m com and the
  // rotational inertia about the joint point, all in the link frame.
  std::vector<double> mass;
  std::vector<Eigen::Vector3d> first_moment;
  std::vector<Eigen::Matrix3d> inertia_joint;
  // Per link, per call: rotation parent -> link (R_local), angular velocity, angular
  // acceleration, classical linear acceleration of the joint point (gravity folded in as
  // a_root = -g), and the force / moment the joint transmits from the parent to the subtree.
  std::vector<Eigen::Matrix<T, 3, 3>> local_rotation;
  std::vector<Eigen::Matrix<T, 3, 1>> omega, alpha, accel, force, moment;
  Eigen::Matrix<T, Eigen::Dynamic, 1> tau;  // size nv, the result
  std::vector<char> in_subtree, needed;     // rnea_link's link masks
};
using DynamicsData = DynamicsDataT<double>;

namespace detail {

template <class T>
inline Eigen::Matrix<T, 3, 1> cross3(const Eigen::Matrix<T, 3, 1>& a,
                                     const Eigen::Matrix<T, 3, 1>& b) {
  return Eigen::Matrix<T, 3, 1>(a(1) * b(2) - a(2) * b(1), a(2) * b(0) - a(0) * b(2),
                                a(0) * b(1) - a(1) * b(0));
}
// Constant (double) vector x T vector.
template <class T>
inline Eigen::Matrix<T, 3, 1> cross_cv(const Eigen::Vector3d& a, const Eigen::Matrix<T, 3, 1>& b) {
  return Eigen::Matrix<T, 3, 1>(b(2) * a(1) - b(1) * a(2), b(0) * a(2) - b(2) * a(0),
                                b(1) * a(0) - b(0) * a(1));
}
template <class T>
inline Eigen::Matrix<T, 3, 1> cross_vc(const Eigen::Matrix<T, 3, 1>& a, const Eigen::Vector3d& b) {
  return Eigen::Matrix<T, 3, 1>(a(1) * b(2) - a(2) * b(1), a(2) * b(0) - a(0) * b(2),
                                a(0) * b(1) - a(1) * b(0));
}
// Constant (double) matrix x T vector.
template <class T>
inline Eigen::Matrix<T, 3, 1> mul_c(const Eigen::Matrix3d& m, const Eigen::Matrix<T, 3, 1>& v) {
  return Eigen::Matrix<T, 3, 1>(v(0) * m(0, 0) + v(1) * m(0, 1) + v(2) * m(0, 2),
                                v(0) * m(1, 0) + v(1) * m(1, 1) + v(2) * m(1, 2),
                                v(0) * m(2, 0) + v(1) * m(2, 1) + v(2) * m(2, 2));
}
template <class T>
inline Eigen::Matrix<T, 3, 1> mul3(const Eigen::Matrix<T, 3, 3>& m,
                                   const Eigen::Matrix<T, 3, 1>& v) {
  return Eigen::Matrix<T, 3, 1>(m(0, 0) * v(0) + m(0, 1) * v(1) + m(0, 2) * v(2),
                                m(1, 0) * v(0) + m(1, 1) * v(1) + m(1, 2) * v(2),
                                m(2, 0) * v(0) + m(2, 1) * v(1) + m(2, 2) * v(2));
}
template <class T>
inline Eigen::Matrix<T, 3, 1> mul3t(const Eigen::Matrix<T, 3, 3>& m,
                                    const Eigen::Matrix<T, 3, 1>& v) {
  return Eigen::Matrix<T, 3, 1>(m(0, 0) * v(0) + m(1, 0) * v(1) + m(2, 0) * v(2),
                                m(0, 1) * v(0) + m(1, 1) * v(1) + m(2, 1) * v(2),
                                m(0, 2) * v(0) + m(1, 2) * v(1) + m(2, 2) * v(2));
}

// Sums of 3-vectors, and in-place accumulation (overloaded below for Jets to fuse the passes).
template <class T>
inline Eigen::Matrix<T, 3, 1> sum3(const Eigen::Matrix<T, 3, 1>& a, const Eigen::Matrix<T, 3, 1>& b,
                                   const Eigen::Matrix<T, 3, 1>& c) {
  return Eigen::Matrix<T, 3, 1>(a(0) + b(0) + c(0), a(1) + b(1) + c(1), a(2) + b(2) + c(2));
}
template <class T>
inline void add_to(Eigen::Matrix<T, 3, 1>& r, const Eigen::Matrix<T, 3, 1>& a) {
  r(0) += a(0);
  r(1) += a(1);
  r(2) += a(2);
}
template <class T>
inline void add_to(Eigen::Matrix<T, 3, 1>& r, const Eigen::Matrix<T, 3, 1>& a,
                   const Eigen::Matrix<T, 3, 1>& b) {
  r(0) += a(0) + b(0);
  r(1) += a(1) + b(1);
  r(2) += a(2) + b(2);
}
// m a + b + c with a constant m.
template <class T>
inline Eigen::Matrix<T, 3, 1> scaled_sum3(double m, const Eigen::Matrix<T, 3, 1>& a,
                                          const Eigen::Matrix<T, 3, 1>& b,
                                          const Eigen::Matrix<T, 3, 1>& c) {
  return Eigen::Matrix<T, 3, 1>(a(0) * m + b(0) + c(0), a(1) * m + b(1) + c(1),
                                a(2) * m + b(2) + c(2));
}

// Rotation by angle about a constant unit axis (Rodrigues).
template <class T>
inline void axis_angle_matrix(const Eigen::Vector3d& u, const T& angle, Eigen::Matrix<T, 3, 3>& r) {
  using std::cos;
  using std::sin;
  const T c = cos(angle), s = sin(angle), k = T(1) - c;
  r(0, 0) = c + k * (u(0) * u(0));
  r(1, 1) = c + k * (u(1) * u(1));
  r(2, 2) = c + k * (u(2) * u(2));
  r(0, 1) = k * (u(0) * u(1)) - s * u(2);
  r(1, 0) = k * (u(0) * u(1)) + s * u(2);
  r(0, 2) = k * (u(0) * u(2)) + s * u(1);
  r(2, 0) = k * (u(0) * u(2)) - s * u(1);
  r(1, 2) = k * (u(1) * u(2)) - s * u(0);
  r(2, 1) = k * (u(1) * u(2)) + s * u(0);
}

template <class T>
inline Eigen::Matrix<T, 3, 3> quaternion_matrix(const T& w, const T& x, const T& y, const T& z) {
  return rotation_of(Eigen::Quaternion<T>(w, x, y, z));
}

// The same products fused for ceres::Jet: one pass over the derivative parts per output instead
// of one per multiply and add (about 3x fewer memory passes on Jet<double, 16>).
template <int N>
using JetN = ceres::Jet<double, N>;
template <int N>
using JetV3 = Eigen::Matrix<JetN<N>, 3, 1>;

template <int N>
inline JetV3<N> mul3t(const Eigen::Matrix<JetN<N>, 3, 3>& m, const JetV3<N>& v) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    const JetN<N>&m0 = m(0, j), &m1 = m(1, j), &m2 = m(2, j);
    r(j).a = m0.a * v(0).a + m1.a * v(1).a + m2.a * v(2).a;
    r(j).v = m0.a * v(0).v + v(0).a * m0.v + m1.a * v(1).v + v(1).a * m1.v + m2.a * v(2).v +
             v(2).a * m2.v;
  }
  return r;
}
template <int N>
inline JetV3<N> mul3(const Eigen::Matrix<JetN<N>, 3, 3>& m, const JetV3<N>& v) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    const JetN<N>&m0 = m(j, 0), &m1 = m(j, 1), &m2 = m(j, 2);
    r(j).a = m0.a * v(0).a + m1.a * v(1).a + m2.a * v(2).a;
    r(j).v = m0.a * v(0).v + v(0).a * m0.v + m1.a * v(1).v + v(1).a * m1.v + m2.a * v(2).v +
             v(2).a * m2.v;
  }
  return r;
}
template <int N>
inline JetV3<N> mul_c(const Eigen::Matrix3d& m, const JetV3<N>& v) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    r(j).a = m(j, 0) * v(0).a + m(j, 1) * v(1).a + m(j, 2) * v(2).a;
    r(j).v = m(j, 0) * v(0).v + m(j, 1) * v(1).v + m(j, 2) * v(2).v;
  }
  return r;
}
template <int N>
inline JetV3<N> cross3(const JetV3<N>& a, const JetV3<N>& b) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    const int k = (j + 1) % 3, l = (j + 2) % 3;  // r_j = a_k b_l - a_l b_k
    r(j).a = a(k).a * b(l).a - a(l).a * b(k).a;
    r(j).v = a(k).a * b(l).v + b(l).a * a(k).v - a(l).a * b(k).v - b(k).a * a(l).v;
  }
  return r;
}
template <int N>
inline JetV3<N> cross_vc(const JetV3<N>& a, const Eigen::Vector3d& b) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    const int k = (j + 1) % 3, l = (j + 2) % 3;
    r(j).a = a(k).a * b(l) - a(l).a * b(k);
    r(j).v = b(l) * a(k).v - b(k) * a(l).v;
  }
  return r;
}
template <int N>
inline JetV3<N> cross_cv(const Eigen::Vector3d& a, const JetV3<N>& b) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    const int k = (j + 1) % 3, l = (j + 2) % 3;
    r(j).a = a(k) * b(l).a - a(l) * b(k).a;
    r(j).v = a(k) * b(l).v - a(l) * b(k).v;
  }
  return r;
}

template <int N>
inline JetV3<N> sum3(const JetV3<N>& a, const JetV3<N>& b, const JetV3<N>& c) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    r(j).a = a(j).a + b(j).a + c(j).a;
    r(j).v = a(j).v + b(j).v + c(j).v;
  }
  return r;
}
template <int N>
inline void add_to(JetV3<N>& r, const JetV3<N>& a) {
  for (int j = 0; j < 3; ++j) {
    r(j).a += a(j).a;
    r(j).v += a(j).v;
  }
}
template <int N>
inline void add_to(JetV3<N>& r, const JetV3<N>& a, const JetV3<N>& b) {
  for (int j = 0; j < 3; ++j) {
    r(j).a += a(j).a + b(j).a;
    r(j).v += a(j).v + b(j).v;
  }
}
template <int N>
inline JetV3<N> scaled_sum3(double m, const JetV3<N>& a, const JetV3<N>& b, const JetV3<N>& c) {
  JetV3<N> r;
  for (int j = 0; j < 3; ++j) {
    r(j).a = m * a(j).a + b(j).a + c(j).a;
    r(j).v = m * a(j).v + b(j).v + c(j).v;
  }
  return r;
}

}  // namespace detail

// Log map of a rotation given as a quaternion (w, x, y, z) that need not be unit: the rotation
// vector theta * axis, |theta| <= pi. Smooth through the identity (a series near zero angle),
// so derivatives of Jets stay finite there.
template <class T>
Eigen::Matrix<T, 3, 1> quaternion_log(T w, T x, T y, T z) {
  using std::atan2;
  using std::sqrt;
  if (w < T(0)) {
    w = -w;
    x = -x;
    y = -y;
    z = -z;
  }
  const T s2 = x * x + y * y + z * z;
  T factor;
  if (s2 < T(1e-14) * (w * w)) {
    // 2 atan(s / w) / s = (2 / w) (1 - s^2 / (3 w^2) + ...); the next term is ~1e-28 here.
    factor = (T(2) / w) * (T(1) - s2 / (T(3) * w * w));
  } else {
    const T s = sqrt(s2);
    factor = T(2) * atan2(s, w) / s;
  }
  return Eigen::Matrix<T, 3, 1>(factor * x, factor * y, factor * z);
}

// Exp map, the inverse of quaternion_log: the unit quaternion of the rotation vector r
// (angle |r| about r / |r|). A series below |r| = 1e-6 keeps Jet derivatives finite at zero.
template <class T>
Eigen::Quaternion<T> quaternion_exp(const Eigen::Matrix<T, 3, 1>& r) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T t2 = r(0) * r(0) + r(1) * r(1) + r(2) * r(2);
  T w, k;  // q = (w, k r)
  if (t2 < T(1e-12)) {
    // cos(t/2) = 1 - t^2/8 + ..., sin(t/2)/t = 1/2 - t^2/48 + ...
    w = T(1) - t2 / T(8);
    k = T(0.5) - t2 / T(48);
  } else {
    const T t = sqrt(t2);
    w = cos(t / T(2));
    k = sin(t / T(2)) / t;
  }
  return Eigen::Quaternion<T>(w, k * r(0), k * r(1), k * r(2));
}

// log(conj(a) * b): the rotation from a to b expressed in a's frame (= in b's frame).
template <class T>
Eigen::Matrix<T, 3, 1> relative_rotation_log(const Eigen::Quaternion<T>& a,
                                             const Eigen::Quaternion<T>& b) {
  // conj(a) * b, component by component (Jet-friendly).
  const T w = a.w() * b.w() + a.x() * b.x() + a.y() * b.y() + a.z() * b.z();
  const T x = a.w() * b.x() - a.x() * b.w() - a.y() * b.z() + a.z() * b.y();
  const T y = a.w() * b.y() + a.x() * b.z() - a.y() * b.w() - a.z() * b.x();
  const T z = a.w() * b.z() - a.x() * b.y() + a.y() * b.x() - a.z() * b.w();
  return quaternion_log(w, x, y, z);
}

template <class T>
DynamicsDataT<T>::DynamicsDataT(const Model& model) {
  const int n = model.size();
  mass.resize(n);
  first_moment.resize(n);
  inertia_joint.resize(n);
  for (int i = 0; i < n; ++i) {
    const Link& link = model.links[i];
    const Eigen::Vector3d& c = link.com;
    mass[i] = link.mass;
    first_moment[i] = link.mass * c;
    // Parallel axis: I_joint = I_com + m (|c|^2 E - c c^T).
    inertia_joint[i] = link.inertia + link.mass * (c.squaredNorm() * Eigen::Matrix3d::Identity() -
                                                   c * c.transpose());
  }
  local_rotation.assign(n, Eigen::Matrix<T, 3, 3>::Identity());
  const Eigen::Matrix<T, 3, 1> zero = Eigen::Matrix<T, 3, 1>::Constant(T(0));
  omega.assign(n, zero);
  alpha.assign(n, zero);
  accel.assign(n, zero);
  force.assign(n, zero);
  moment.assign(n, zero);
  tau = Eigen::Matrix<T, Eigen::Dynamic, 1>::Constant(model.nv, T(0));
  in_subtree.assign(n, 0);
  needed.assign(n, 0);
}

namespace detail {

template <class T>
void check_rnea_sizes(const Model& model, const DynamicsDataT<T>& data, const VectorX<T>& q,
                      const VectorX<T>& v, const VectorX<T>& a, const char* who) {
  if (q.size() != model.nq || v.size() != model.nv || a.size() != model.nv ||
      static_cast<int>(data.mass.size()) != model.size() || data.tau.size() != model.nv)
    throw std::invalid_argument(std::string(who) + ": sizes q " + std::to_string(q.size()) +
                                ", v " + std::to_string(v.size()) + ", a " +
                                std::to_string(a.size()) + " or data do not match the model (nq " +
                                std::to_string(model.nq) + ", nv " + std::to_string(model.nv) +
                                ")");
}

// Forward step of link i (its parent done): velocity, acceleration, own inertial wrench about
// the joint into force / moment.
template <class T>
inline void rnea_forward_step(const Model& model, DynamicsDataT<T>& data, const VectorX<T>& q,
                              const VectorX<T>& v, const VectorX<T>& a, int i) {
  using V3 = Eigen::Matrix<T, 3, 1>;
  const Link& link = model.links[i];
  Eigen::Matrix<T, 3, 3>& E = data.local_rotation[i];
  V3& w = data.omega[i];
  V3& dw = data.alpha[i];
  V3& acc = data.accel[i];
  const int iq = link.idx_q, iv = link.idx_v;
  if (link.parent < 0) {
    E = quaternion_matrix(q(iq + 3), q(iq + 4), q(iq + 5), q(iq + 6));
    w = V3(v(iv + 3), v(iv + 4), v(iv + 5));
    dw = V3(a(iv + 3), a(iv + 4), a(iv + 5));
    const V3 lin(a(iv) - T(model.gravity(0)), a(iv + 1) - T(model.gravity(1)),
                 a(iv + 2) - T(model.gravity(2)));
    acc = mul3t(E, lin);
  } else {
    const int p = link.parent;
    const V3& wp = data.omega[p];
    const V3& dwp = data.alpha[p];
    // Joint-point acceleration in the parent frame, then everything into the child frame.
    const V3 acc_parent =
        sum3(data.accel[p], cross_vc(dwp, link.offset), cross3(wp, cross_vc(wp, link.offset)));
    switch (link.joint) {
      case JointType::Ball: {
        E = quaternion_matrix(q(iq), q(iq + 1), q(iq + 2), q(iq + 3));
        const V3 s(v(iv), v(iv + 1), v(iv + 2));
        const V3 wpl = mul3t(E, wp);
        w = wpl + s;
        dw = sum3(mul3t(E, dwp), V3(a(iv), a(iv + 1), a(iv + 2)), cross3(wpl, s));
        break;
      }
      case JointType::Hinge: {
        axis_angle_matrix(link.axis, q(iq), E);
        const V3 s(link.axis(0) * v(iv), link.axis(1) * v(iv), link.axis(2) * v(iv));
        const V3 wpl = mul3t(E, wp);
        w = wpl + s;
        dw = sum3(mul3t(E, dwp),
                  V3(link.axis(0) * a(iv), link.axis(1) * a(iv), link.axis(2) * a(iv)),
                  cross3(wpl, s));
        break;
      }
      default: {  // Fixed (a Free joint is only allowed at the root)
        E.setIdentity();
        w = wp;
        dw = dwp;
        break;
      }
    }
    acc = mul3t(E, acc_parent);
  }
  const Eigen::Vector3d& h = data.first_moment[i];
  const Eigen::Matrix3d& I = data.inertia_joint[i];
  const double m = data.mass[i];
  data.force[i] = scaled_sum3(m, acc, cross_vc(dw, h), cross3(w, cross_vc(w, h)));
  data.moment[i] = sum3(mul_c(I, dw), cross3(w, mul_c(I, w)), cross_cv(h, acc));
}

// Backward step of link i (its children done): its joint torque from the subtree's wrench,
// then that wrench added to the parent's (when add_to_parent).
template <class T>
inline void rnea_backward_step(const Model& model, DynamicsDataT<T>& data, int i,
                               bool add_to_parent) {
  using V3 = Eigen::Matrix<T, 3, 1>;
  const Link& link = model.links[i];
  auto& tau = data.tau;
  const int iv = link.idx_v;
  const V3& f = data.force[i];
  const V3& nm = data.moment[i];
  switch (link.joint) {
    case JointType::Free: {
      const V3 fw = mul3(data.local_rotation[i], f);
      tau(iv) = fw(0);
      tau(iv + 1) = fw(1);
      tau(iv + 2) = fw(2);
      tau(iv + 3) = nm(0);
      tau(iv + 4) = nm(1);
      tau(iv + 5) = nm(2);
      break;
    }
    case JointType::Ball:
      tau(iv) = nm(0);
      tau(iv + 1) = nm(1);
      tau(iv + 2) = nm(2);
      break;
    case JointType::Hinge:
      tau(iv) = nm(0) * link.axis(0) + nm(1) * link.axis(1) + nm(2) * link.axis(2);
      break;
    case JointType::Fixed:
      break;
  }
  if (add_to_parent && link.parent >= 0) {
    const int p = link.parent;
    const V3 fp = mul3(data.local_rotation[i], f);
    add_to(data.force[p], fp);
    add_to(data.moment[p], mul3(data.local_rotation[i], nm), cross_cv(link.offset, fp));
  }
}

}  // namespace detail

// Inverse dynamics: data.tau = M(q) a + h(q, v) + g(q), the generalised forces that produce the
// acceleration a at state (q, v) under model.gravity, in MuJoCo's layout (docs/architecture.md):
//   q: size model.nq, root [px py pz qw qx qy qz], then ball [qw qx qy qz] / hinge [angle];
//      quaternions need not be unit (they are normalised implicitly).
//   v: size model.nv, root [v (world), omega (root frame)], ball [omega (child frame, relative
//      to the parent)], hinge [rate]; a: size model.nv, the time derivative of v.
//   data.tau: size model.nv, root [force (world), moment about the root joint (root frame)] —
//      the residual wrench of the floating base —, then ball moments (child frame) and hinge
//      torques.
// Equals MuJoCo's mj_inverse (qfrc_inverse) on the same model without contacts, damping or
// armature (tests/test_dynamics_mujoco.cpp). Allocates nothing.
template <class T>
void rnea(const Model& model, DynamicsDataT<T>& data, const Eigen::Matrix<T, Eigen::Dynamic, 1>& q,
          const Eigen::Matrix<T, Eigen::Dynamic, 1>& v,
          const Eigen::Matrix<T, Eigen::Dynamic, 1>& a) {
  detail::check_rnea_sizes(model, data, q, v, a, "rnea");
  const int n = model.size();
  // Forward pass from the root outwards, backward pass from the leaves inwards.
  for (int i = 0; i < n; ++i) detail::rnea_forward_step(model, data, q, v, a, i);
  for (int i = n - 1; i >= 0; --i) detail::rnea_backward_step(model, data, i, true);
}

// The joint torque of one link only (the whole body moving as (q, v, a)): the forward pass runs
// over the link's ancestors and its subtree, the backward pass over its subtree — the other
// links do not affect it. Afterwards data.tau holds, at the link's dofs and at those of every
// link in its subtree, what rnea would give; the other entries are stale. For a hand that is 6
// links forward and 1 backward (of 17), for the root all of them. Allocates nothing.
template <class T>
void rnea_link(const Model& model, DynamicsDataT<T>& data,
               const Eigen::Matrix<T, Eigen::Dynamic, 1>& q,
               const Eigen::Matrix<T, Eigen::Dynamic, 1>& v,
               const Eigen::Matrix<T, Eigen::Dynamic, 1>& a, int link) {
  detail::check_rnea_sizes(model, data, q, v, a, "rnea_link");
  const int n = model.size();
  if (link < 0 || link >= n)
    throw std::invalid_argument("rnea_link: link " + std::to_string(link) + " is not in [0, " +
                                std::to_string(n) + ")");
  // Parents come before children: a link is in the subtree when its parent is.
  std::vector<char>& in_subtree = data.in_subtree;
  std::vector<char>& needed = data.needed;
  for (int i = 0; i < n; ++i) {
    in_subtree[i] =
        i == link || (i > link && model.links[i].parent >= 0 && in_subtree[model.links[i].parent]);
    needed[i] = in_subtree[i];
  }
  for (int p = model.links[link].parent; p >= 0; p = model.links[p].parent) needed[p] = 1;
  for (int i = 0; i < n; ++i)
    if (needed[i]) detail::rnea_forward_step(model, data, q, v, a, i);
  for (int i = n - 1; i >= link; --i)
    if (in_subtree[i]) detail::rnea_backward_step(model, data, i, i != link);
}

// Compiled once in dynamics.cpp.
extern template struct DynamicsDataT<double>;
extern template void rnea<double>(const Model&, DynamicsDataT<double>&, const VectorX<double>&,
                                  const VectorX<double>&, const VectorX<double>&);

// The double version as a plain function, so Eigen expressions (VectorXd::Zero(nv), ...) can be
// passed directly (they are evaluated into temporaries, which allocates; hot loops pass vectors).
inline void rnea(const Model& model, DynamicsData& data, const Eigen::VectorXd& q,
                 const Eigen::VectorXd& v, const Eigen::VectorXd& a) {
  rnea<double>(model, data, q, v, a);
}

// Paper eqs. 11-12 on the rotation group: the state (q, v, a) at frame f from the poses at
// f - 1, f, f + 1, H seconds apart (H = 1 / fps). With the body-frame increments
// d+ = log(R_f^T R_{f+1}) and d- = log(R_{f-1}^T R_f) (root world rotation, or a link's local
// rotation), v = (d+ + d-) / 2H and a = (d+ - d-) / H^2; the root position and hinge angles use
// the plain differences of eqs. 11-12. q is the current pose (pose_to_q layout).
// q, v, a are resized to nq, nv, nv when their size differs.
template <class T>
void finite_difference_state(const Model& model, const PoseT<T>& prev, const PoseT<T>& cur,
                             const PoseT<T>& next, double H, Eigen::Matrix<T, Eigen::Dynamic, 1>& q,
                             Eigen::Matrix<T, Eigen::Dynamic, 1>& v,
                             Eigen::Matrix<T, Eigen::Dynamic, 1>& a) {
  const int n = model.size();
  if (static_cast<int>(prev.rotations.size()) != n || static_cast<int>(cur.rotations.size()) != n ||
      static_cast<int>(next.rotations.size()) != n)
    throw std::invalid_argument("finite_difference_state: poses must have one rotation per link (" +
                                std::to_string(n) + ")");
  if (!(H > 0)) throw std::invalid_argument("finite_difference_state: H must be > 0");
  if (q.size() != model.nq) q.resize(model.nq);
  if (v.size() != model.nv) v.resize(model.nv);
  if (a.size() != model.nv) a.resize(model.nv);
  const T inv2h = T(0.5 / H), invh2 = T(1.0 / (H * H));
  for (int i = 0; i < n; ++i) {
    const Link& link = model.links[i];
    const int iq = link.idx_q, iv = link.idx_v;
    const Eigen::Quaternion<T>& rc = cur.rotations[i];
    switch (link.joint) {
      case JointType::Free: {
        for (int k = 0; k < 3; ++k) {
          q(iq + k) = cur.root_position(k);
          v(iv + k) = (next.root_position(k) - prev.root_position(k)) * inv2h;
          a(iv + k) =
              (next.root_position(k) - T(2) * cur.root_position(k) + prev.root_position(k)) * invh2;
        }
        q(iq + 3) = rc.w();
        q(iq + 4) = rc.x();
        q(iq + 5) = rc.y();
        q(iq + 6) = rc.z();
        const Eigen::Matrix<T, 3, 1> dp = relative_rotation_log(rc, next.rotations[i]);
        const Eigen::Matrix<T, 3, 1> dm = relative_rotation_log(prev.rotations[i], rc);
        for (int k = 0; k < 3; ++k) {
          v(iv + 3 + k) = (dp(k) + dm(k)) * inv2h;
          a(iv + 3 + k) = (dp(k) - dm(k)) * invh2;
        }
        break;
      }
      case JointType::Ball: {
        q(iq) = rc.w();
        q(iq + 1) = rc.x();
        q(iq + 2) = rc.y();
        q(iq + 3) = rc.z();
        const Eigen::Matrix<T, 3, 1> dp = relative_rotation_log(rc, next.rotations[i]);
        const Eigen::Matrix<T, 3, 1> dm = relative_rotation_log(prev.rotations[i], rc);
        for (int k = 0; k < 3; ++k) {
          v(iv + k) = (dp(k) + dm(k)) * inv2h;
          a(iv + k) = (dp(k) - dm(k)) * invh2;
        }
        break;
      }
      case JointType::Hinge: {
        // Angle about the axis; the increments are taken on the group so they never wrap.
        const Eigen::Vector3d& u = link.axis;
        const Eigen::Matrix<T, 3, 1> lc = quaternion_log(rc.w(), rc.x(), rc.y(), rc.z());
        const Eigen::Matrix<T, 3, 1> dp = relative_rotation_log(rc, next.rotations[i]);
        const Eigen::Matrix<T, 3, 1> dm = relative_rotation_log(prev.rotations[i], rc);
        const T angle = lc(0) * u(0) + lc(1) * u(1) + lc(2) * u(2);
        const T up = dp(0) * u(0) + dp(1) * u(1) + dp(2) * u(2);
        const T um = dm(0) * u(0) + dm(1) * u(1) + dm(2) * u(2);
        q(iq) = angle;
        v(iv) = (up + um) * inv2h;
        a(iv) = (up - um) * invh2;
        break;
      }
      case JointType::Fixed:
        break;
    }
  }
}

// The model as a MuJoCo MJCF document (nested bodies named as the links, one joint per link
// named as the link: freejoint / ball / hinge, none when fixed; explicit <inertial pos mass
// fullinertia>; gravity = model.gravity; contacts off, no damping, armature or geoms), so
// mj_inverse computes the same tau as rnea. Used by the MuJoCo tests and benchmarks.
std::string model_to_mjcf(const Model& model);

}  // namespace kagami
