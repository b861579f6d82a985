// The keyframe spline: exact keys, tangent rules, derivatives, errors, quaternion tracks.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "kagami/body.hpp"
#include "kagami/spline.hpp"

using namespace kagami;

namespace {
const std::vector<double> kKnots = {1, 4, 10, 12, 30};
Eigen::MatrixXd key_values() {
  Eigen::MatrixXd v(5, 2);
  v << 0.0, 1.0, 2.0, -1.0, 2.5, 0.3, -1.0, 0.2, 0.7, 0.7;
  return v;
}
std::string spline_error(const std::vector<double>& knots, const Eigen::MatrixXd& v) {
  try {
    make_track(knots, v, TangentRule::CatmullRom);
  } catch (const SplineError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Spline, KeyValuesAreReproducedExactly) {
  for (TangentRule rule : {TangentRule::Paper, TangentRule::CatmullRom}) {
    const HermiteTrack t = make_track(kKnots, key_values(), rule);
    EXPECT_EQ(t.dim(), 2);
    for (size_t k = 0; k < kKnots.size(); ++k) {
      double out[2];
      t.evaluate(kKnots[k], out);
      EXPECT_NEAR(out[0], key_values()(k, 0), 1e-12);
      EXPECT_NEAR(out[1], key_values()(k, 1), 1e-12);
    }
  }
}

TEST(Spline, DerivativesMatchFiniteDifferences) {
  for (TangentRule rule : {TangentRule::Paper, TangentRule::CatmullRom}) {
    const HermiteTrack t = make_track(kKnots, key_values(), rule);
    for (double f : {1.5, 3.9, 4.2, 7.0, 11.0, 20.0, 29.9}) {
      double v[2], d1[2], d2[2], vp[2], vm[2], d1p[2], d1m[2];
      const double h = 1e-5;
      t.evaluate(f, v, d1, d2);
      t.evaluate(f + h, vp, d1p);
      t.evaluate(f - h, vm, d1m);
      for (int d = 0; d < 2; ++d) {
        EXPECT_NEAR(d1[d], (vp[d] - vm[d]) / (2 * h), 1e-8) << f;
        EXPECT_NEAR(d2[d], (d1p[d] - d1m[d]) / (2 * h), 1e-6) << f;
      }
    }
  }
}

TEST(Spline, CatmullRomOnALineIsTheLine) {
  // Non-uniform knots, values on a line: the tangents equal the slope and the curve is the line.
  const std::vector<double> knots = {0, 1, 5, 6};
  Eigen::MatrixXd v(4, 1);
  for (int k = 0; k < 4; ++k) v(k, 0) = 3 * knots[k] - 2;
  const HermiteTrack t = make_track(knots, v, TangentRule::CatmullRom);
  for (double f : {0.3, 2.0, 4.4, 5.9}) {
    double out, d1, d2;
    t.evaluate(f, &out, &d1, &d2);
    EXPECT_NEAR(out, 3 * f - 2, 1e-12);
    EXPECT_NEAR(d1, 3, 1e-12);
    EXPECT_NEAR(d2, 0, 1e-12);
  }
  // The interior tangent is (Q[k+1] - Q[k-1]) / (t[k+1] - t[k-1]).
  Eigen::MatrixXd w(3, 1);
  w << 0, 1, 4;
  const HermiteTrack c = make_track({0, 1, 3}, w, TangentRule::CatmullRom);
  EXPECT_NEAR(c.tangent_out(1, 0), 4.0 / 3.0, 1e-15);
  EXPECT_EQ(c.tangent_in(1, 0), c.tangent_out(1, 0));
}

TEST(Spline, PaperTangentsAreNormalisedDifferencesScaledToTheChord) {
  const HermiteTrack t = make_track(kKnots, key_values(), TangentRule::Paper);
  const Eigen::MatrixXd v = key_values();
  for (int k = 1; k < 4; ++k) {
    const Eigen::RowVector2d l = (v.row(k) - v.row(k - 1)).normalized();  // eq. 10
    const double in_speed = (v.row(k) - v.row(k - 1)).norm() / (kKnots[k] - kKnots[k - 1]);
    const double out_speed = (v.row(k + 1) - v.row(k)).norm() / (kKnots[k + 1] - kKnots[k]);
    EXPECT_NEAR((t.tangent_in.row(k) - l * in_speed).norm(), 0, 1e-15);
    EXPECT_NEAR((t.tangent_out.row(k) - l * out_speed).norm(), 0, 1e-15);
  }
  // l_0 is the forward difference: the first segment starts along its chord.
  const Eigen::RowVector2d chord0 = (v.row(1) - v.row(0)) / (kKnots[1] - kKnots[0]);
  EXPECT_NEAR((t.tangent_out.row(0) - chord0).norm(), 0, 1e-15);
}

TEST(Spline, ConstantOutsideTheKeys) {
  const HermiteTrack t = make_track(kKnots, key_values(), TangentRule::CatmullRom);
  double v[2], d1[2];
  t.evaluate(-5, v, d1);
  EXPECT_EQ(v[0], 0.0);
  EXPECT_EQ(d1[0], 0.0);
  t.evaluate(100, v, d1);
  EXPECT_EQ(v[1], 0.7);
}

TEST(Spline, BadKeysAreClearErrors) {
  Eigen::MatrixXd one(1, 1);
  one << 1;
  EXPECT_NE(spline_error({1}, one).find("at least 2"), std::string::npos);
  Eigen::MatrixXd three(3, 1);
  three << 1, 2, 3;
  EXPECT_NE(spline_error({1, 5, 5}, three).find("duplicate"), std::string::npos)
      << spline_error({1, 5, 5}, three);
  EXPECT_NE(spline_error({1, 5, 3}, three).find("unsorted"), std::string::npos);
  EXPECT_NE(spline_error({1, 5}, three).find("3 values for 2 keys"), std::string::npos);
  const Model m = default_body(1.75, 70);
  std::vector<Keyframe> keys = {{10, identity_pose(m)}};
  EXPECT_THROW(make_keyframe_spline(m, keys, TangentRule::Paper), SplineError);
  keys.push_back({5, identity_pose(m)});
  try {
    make_keyframe_spline(m, keys, TangentRule::Paper);
    ADD_FAILURE() << "unsorted keyframes accepted";
  } catch (const SplineError& e) {
    EXPECT_NE(
        std::string(e.what()).find("keyframes[1].frame: 5 comes before keyframes[0].frame 10"),
        std::string::npos)
        << e.what();
  }
  keys[1].frame = 10;
  EXPECT_THROW(make_keyframe_spline(m, keys, TangentRule::Paper), SplineError);
}

TEST(Spline, HermiteSegmentOnJetsMatchesTheTrack) {
  using J = ceres::Jet<double, 2>;
  const HermiteTrack t = make_track(kKnots, key_values(), TangentRule::Paper);
  const int s = t.segment(7.0);
  EXPECT_EQ(s, 1);
  J p0[2], m0[2], p1[2], m1[2], out[2];
  for (int d = 0; d < 2; ++d) {
    p0[d] = J(t.value(s, d));
    m0[d] = J(t.tangent_out(s, d));
    p1[d] = J(t.value(s + 1, d), d);  // derivative w.r.t. the end value
    m1[d] = J(t.tangent_in(s + 1, d));
  }
  hermite_segment(t.knots[s], t.knots[s + 1], p0, m0, p1, m1, 2, 7.0, out);
  double v[2];
  t.evaluate(7.0, v);
  const double u = (7.0 - 4) / 6.0;
  for (int d = 0; d < 2; ++d) {
    EXPECT_NEAR(out[d].a, v[d], 1e-14);
    EXPECT_NEAR(out[d].v[d], -2 * u * u * u + 3 * u * u, 1e-14);  // h01
  }
}

TEST(Spline, MotionSplineKeysAndNoHemisphereFlip) {
  const Model m = default_body(1.75, 70);
  std::vector<Keyframe> keys;
  const int thigh = m.find("thigh_l");
  for (int k = 0; k < 4; ++k) {
    Pose p = identity_pose(m);
    p.root_position += Eigen::Vector3d(0.3 * k, 0.1 * k * k, 0.02 * k);
    p.rotations[0] = Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * k, Eigen::Vector3d::UnitZ()));
    Eigen::Quaterniond r(Eigen::AngleAxisd(0.2 + 0.3 * k, Eigen::Vector3d(1, 0.2, 0).normalized()));
    if (k % 2 == 1) r.coeffs() = -r.coeffs();  // same rotation, other hemisphere
    p.rotations[thigh] = r;
    keys.push_back({1 + 10 * k + k * k, p});
  }
  for (TangentRule rule : {TangentRule::Paper, TangentRule::CatmullRom}) {
    const MotionSpline s = make_keyframe_spline(m, keys, rule);
    ASSERT_EQ(s.rotation.size(), 17u);
    for (const Keyframe& key : keys) {
      const Pose p = s.evaluate(m, key.frame);
      EXPECT_NEAR((p.root_position - key.pose.root_position).norm(), 0, 1e-12);
      for (int i = 0; i < m.size(); ++i)
        EXPECT_NEAR(p.rotations[i].angularDistance(key.pose.rotations[i]), 0, 1e-7) << i;
      // Exactly the key's components up to the sign chosen by hemisphere alignment.
      const double dot =
          std::abs(p.rotations[thigh].coeffs().dot(key.pose.rotations[thigh].coeffs()));
      EXPECT_NEAR(dot, 1, 1e-12);
    }
    // Between keys the rotation angle moves monotonically from 0.2 to 1.1 rad about the axis:
    // no flip through the other hemisphere.
    double previous = -1;
    for (double f = keys.front().frame; f <= keys.back().frame; f += 0.5) {
      const Eigen::AngleAxisd aa(s.evaluate(m, f).rotations[thigh]);
      const double angle = aa.axis().x() > 0 ? aa.angle() : -aa.angle();
      EXPECT_GT(angle, previous - 1e-9) << f;
      EXPECT_LT(angle, 1.2);
      previous = angle;
    }
  }
}
