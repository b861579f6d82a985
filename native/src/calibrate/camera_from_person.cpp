// Camera from the person: closed-form seeds from the vertical vanishing point and the horizon
// (Criminisi's single-view metrology, a walking person as in Lv, Zhao & Nevatia), refined by one
// small least-squares problem over the focal length, pitch, roll, camera height and the person's
// ground position per frame; its spread over bootstrap resamples says how well it is determined.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <sstream>

#include "kagami/calibrate.hpp"
#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "person_camera.hpp"

namespace kagami {

namespace {

using calibrate::person_camera_rotation;
using calibrate::PersonFrameCost;
using calibrate::project_person_point;

constexpr double kDeg = M_PI / 180;

// The landmarks' noise in pixels at a person `size` px tall: BlazePose's joints are 2-3 % of the
// body's height from the truth on the samples; the feet and shoulders points average several.
double point_sigma(double size) { return 0.5 + 0.015 * size; }
// Robust loss scale (units of sigma): frames whose points are further off weigh less.
constexpr double kCauchyScale = 2.0;
// Consecutive frames resampled together: neighbouring frames' landmark errors are alike.
constexpr int kBootstrapBlock = 5;
// Iterations every seed gets, and how many of the best seeds are then refined to the end.
constexpr int kSeedIterations = 12;
constexpr size_t kFinalSeeds = 3;

struct Estimate {
  double focal = 0;
  double angles[2] = {0, 0};            // pitch, roll (radians)
  double height = 0;                    // m
  std::vector<Eigen::Vector3d> ground;  // x, y; the shoulders' height over their average
  double cost = 0;
};

struct Setup {
  const std::vector<PersonFrame>& frames;
  int width, height;
  double cx, cy, scale;  // principal point; the coordinate scale of the closed-form steps
  double z_feet, z_top;  // m above the floor
  double spread;         // m: the shoulders' rise and fall (0: none)
};

Eigen::Vector3d normalised(const Setup& s, const Eigen::Vector2d& p) {
  return Eigen::Vector3d((p.x() - s.cx) / s.scale, (p.y() - s.cy) / s.scale, 1.0);
}

// The point nearest every feet-to-shoulders line (homogeneous, normalised coordinates): the
// vertical vanishing point, at infinity when the camera is level.
Eigen::Vector3d vertical_vanishing_point(const Setup& s) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  for (const PersonFrame& f : s.frames) {
    Eigen::Vector3d l = normalised(s, f.feet).cross(normalised(s, f.shoulders));
    l /= l.head<2>().norm();
    m += l * l.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(m);
  return eig.eigenvectors().col(0);
}

// The horizon (normalised coordinates, a^2 + b^2 = 1) from the person's constant height in every
// frame: Criminisi's alpha*Z = -|b x t| / ((l.b) |v x t|) for equal Z is linear in (l, 1/(alpha
// Z)).
bool horizon_line(const Setup& s, const Eigen::Vector3d& v, Eigen::Vector3d* horizon) {
  Eigen::MatrixXd a(s.frames.size(), 4);
  for (size_t i = 0; i < s.frames.size(); ++i) {
    const Eigen::Vector3d b = normalised(s, s.frames[i].feet);
    const Eigen::Vector3d t = normalised(s, s.frames[i].shoulders);
    a.row(i).head<3>() = b.transpose() * v.cross(t).norm();
    a(i, 3) = b.cross(t).norm();
    a.row(i) /= a.row(i).norm();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d x = svd.matrixV().col(3);
  const double n = x.head<2>().norm();
  if (!(n > 1e-12)) return false;
  *horizon = x.head<3>() / n;
  return true;
}

// f^2 = (signed distance of the principal point to the horizon) x (the vanishing point's offset
// along the horizon's normal); false when noise makes it meaningless.
bool closed_form_focal(const Eigen::Vector3d& v, const Eigen::Vector3d& horizon, double* focal) {
  if (std::abs(v.z()) < 1e-9) return false;
  const double f2 = horizon.z() * (horizon.x() * v.x() + horizon.y() * v.y()) / v.z();
  if (!(f2 > 0)) return false;
  *focal = std::sqrt(f2);
  return true;
}

// The ray of pixel p in the solve's world (camera at the origin's vertical, looking along +Y).
Eigen::Vector3d world_ray(const Setup& s, const Estimate& e, const Eigen::Vector2d& p) {
  const Eigen::Matrix3d R = person_camera_rotation(e.angles);
  return R.transpose() * Eigen::Vector3d((p.x() - s.cx) / e.focal, (p.y() - s.cy) / e.focal, 1);
}

// A seed: the world's up in camera axes at a focal length give pitch and roll, the person's
// height gives the camera's (the median over frames), then the ground positions follow. False
// when the seed is unusable.
bool seed_from_up(const Setup& s, Eigen::Vector3d up, double focal, Estimate* e) {
  if (!(up.norm() > 0)) return false;
  up.normalize();
  if (up.y() > 0) up = -up;
  e->focal = focal;
  e->angles[0] = std::asin(std::clamp(up.z(), -1.0, 1.0));
  e->angles[1] = std::atan2(up.x(), -up.y());
  std::vector<double> heights;
  for (const PersonFrame& f : s.frames) {
    const Eigen::Vector3d rf = world_ray(s, *e, f.feet), rt = world_ray(s, *e, f.shoulders);
    if (!(rf.z() < 0)) continue;
    const double k = 1 - (rt.z() / rt.head<2>().norm()) / (rf.z() / rf.head<2>().norm());
    if (k > 0.05) heights.push_back(s.z_feet + (s.z_top - s.z_feet) / k);
  }
  if (heights.size() < s.frames.size() / 2 + 1) return false;
  std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
  e->height = heights[heights.size() / 2];
  if (!(e->height > s.z_feet + 0.01)) return false;
  e->ground.clear();
  for (const PersonFrame& f : s.frames) {
    Eigen::Vector3d rf = world_ray(s, *e, f.feet);
    if (!(rf.z() < -1e-6)) rf.z() = -1e-6;
    const double lambda = (s.z_feet - e->height) / rf.z();
    e->ground.emplace_back(lambda * rf.x(), lambda * rf.y(), 0.0);
  }
  // Every point in front of the camera, else the solve cannot start from here.
  for (const Eigen::Vector3d& g : e->ground) {
    double uv[2];
    const double lowered = e->height - g.z();
    if (!project_person_point(&e->focal, e->angles, &e->height, g.data(), s.z_feet, s.cx, s.cy,
                              uv) ||
        !project_person_point(&e->focal, e->angles, &lowered, g.data(), s.z_top, s.cx, s.cy, uv)) {
      return false;
    }
  }
  return true;
}

// The least-squares refinement over `use` (indices into s.frames, repeats allowed), starting
// from and writing into *e. The focal length stays as it is when fixed. False when the solve
// could not start or failed (a point behind the camera).
bool refine(const Setup& s, const std::vector<int>& use, bool focal_fixed, Estimate* e,
            int iterations = 200) {
  ceres::Problem problem;
  for (int i : use) {
    const PersonFrame& f = s.frames[i];
    problem.AddResidualBlock(PersonFrameCost::Create(f.feet, f.shoulders, s.z_feet, s.z_top, s.cx,
                                                     s.cy, point_sigma(f.size)),
                             new ceres::CauchyLoss(kCauchyScale), &e->focal, e->angles, &e->height,
                             e->ground[i].data());
  }
  for (int i : use) {
    if (s.spread > 0) {
      problem.AddResidualBlock(calibrate::ShoulderHeightPrior::Create(s.spread), nullptr,
                               e->ground[i].data());
    } else {
      problem.SetManifold(e->ground[i].data(), new ceres::SubsetManifold(3, {2}));
    }
  }
  if (focal_fixed) {
    problem.SetParameterBlockConstant(&e->focal);
  } else {
    problem.SetParameterLowerBound(&e->focal, 0, 0.05 * s.scale);
    problem.SetParameterUpperBound(&e->focal, 0, 50 * s.scale);
  }
  for (int k = 0; k < 2; ++k) {
    problem.SetParameterLowerBound(e->angles, k, -85 * kDeg);
    problem.SetParameterUpperBound(e->angles, k, 85 * kDeg);
  }
  problem.SetParameterLowerBound(&e->height, 0, s.z_feet + 0.01);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;
  options.max_num_iterations = iterations;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  e->cost = summary.final_cost;
  return summary.IsSolutionUsable() && summary.termination_type != ceres::FAILURE;
}

void check_cancel(const CameraFromPersonOptions& o) {
  if (o.cancel && o.cancel->load()) throw Cancelled();
}

// Seeds over focal lengths of 15-120 degrees across the image (and the closed form's, when it
// has one), each with the up direction the horizon gives, the one the vertical vanishing point
// gives and a few pitches; each refined, the best fit wins.
Estimate best_fit(const Setup& s, const CameraFromPersonOptions& o) {
  const Eigen::Vector3d v = vertical_vanishing_point(s);
  Eigen::Vector3d horizon;
  const bool has_horizon = horizon_line(s, v, &horizon);
  std::vector<double> focals;
  if (o.focal_px > 0) {
    focals.push_back(o.focal_px);
  } else {
    double f;
    if (has_horizon && closed_form_focal(v, horizon, &f)) focals.push_back(f * s.scale);
    for (double fov = 15; fov <= 120; fov += 15) {
      focals.push_back(0.5 * s.width / std::tan(0.5 * fov * kDeg));
    }
  }
  std::vector<int> all(s.frames.size());
  std::iota(all.begin(), all.end(), 0);
  // Every seed a few iterations, then the most promising ones to the end.
  std::vector<Estimate> tried;
  for (double focal : focals) {
    const double fn = focal / s.scale;
    std::vector<Eigen::Vector3d> ups = {Eigen::Vector3d(v.x(), v.y(), fn * v.z())};
    if (has_horizon) ups.emplace_back(fn * horizon.x(), fn * horizon.y(), horizon.z());
    for (double pitch : {-30.0, -10.0, 0.0}) {
      ups.emplace_back(0, -std::cos(pitch * kDeg), std::sin(pitch * kDeg));
    }
    for (const Eigen::Vector3d& up : ups) {
      check_cancel(o);
      Estimate e;
      if (!seed_from_up(s, up, focal, &e)) continue;
      if (refine(s, all, o.focal_px > 0, &e, kSeedIterations)) tried.push_back(e);
    }
  }
  std::sort(tried.begin(), tried.end(),
            [](const Estimate& a, const Estimate& b) { return a.cost < b.cost; });
  Estimate best;
  bool found = false;
  for (size_t k = 0; k < std::min<size_t>(tried.size(), kFinalSeeds); ++k) {
    check_cancel(o);
    Estimate e = tried[k];
    if (!refine(s, all, o.focal_px > 0, &e)) continue;
    if (!found || e.cost < best.cost) best = e;
    found = true;
  }
  if (!found) {
    throw CalibrationError(
        "no camera fits the person's feet and shoulders (is the floor flat and the person "
        "upright?)");
  }
  return best;
}

// Standard deviations of the four camera unknowns over resamples of the frames in blocks.
CameraParameters bootstrap_spread(const Setup& s, const Estimate& fit,
                                  const CameraFromPersonOptions& o) {
  const int n = static_cast<int>(s.frames.size());
  const int blocks = (n + kBootstrapBlock - 1) / kBootstrapBlock;
  std::mt19937 rng(20261223);
  std::uniform_int_distribution<int> pick(0, blocks - 1);
  std::vector<Eigen::Vector4d> samples;
  for (int r = 0; r < o.bootstrap; ++r) {
    check_cancel(o);
    std::vector<int> use;
    for (int b = 0; b < blocks; ++b) {
      const int first = pick(rng) * kBootstrapBlock;
      for (int i = first; i < std::min(n, first + kBootstrapBlock); ++i) use.push_back(i);
    }
    Estimate e = fit;
    if (!refine(s, use, o.focal_px > 0, &e)) continue;
    samples.emplace_back(e.focal, e.angles[0] / kDeg, e.angles[1] / kDeg, e.height);
  }
  CameraParameters sd;
  if (samples.size() < 2) return sd;
  Eigen::Vector4d mean = Eigen::Vector4d::Zero(), var = Eigen::Vector4d::Zero();
  for (const auto& x : samples) mean += x;
  mean /= double(samples.size());
  for (const auto& x : samples) var += (x - mean).cwiseAbs2();
  var /= double(samples.size() - 1);
  sd.focal_px = std::sqrt(var[0]);
  sd.pitch_deg = std::sqrt(var[1]);
  sd.roll_deg = std::sqrt(var[2]);
  sd.height_m = std::sqrt(var[3]);
  return sd;
}

std::string fixed(double x, int digits) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(digits);
  out << x;
  return out.str();
}

// The person's image size, robustly largest over smallest, minus 1.
double depth_change(const std::vector<PersonFrame>& frames) {
  std::vector<double> sizes;
  for (const PersonFrame& f : frames) sizes.push_back(f.size);
  std::sort(sizes.begin(), sizes.end());
  const size_t n = sizes.size();
  return sizes[std::min(n - 1, n * 9 / 10)] / sizes[n / 10] - 1;
}

// The horizontal spread of the feet, a share of the image width.
double across_spread(const std::vector<PersonFrame>& frames, int width) {
  std::vector<double> u;
  for (const PersonFrame& f : frames) u.push_back(f.feet.x());
  std::sort(u.begin(), u.end());
  const size_t n = u.size();
  return (u[std::min(n - 1, n * 9 / 10)] - u[n / 10]) / width;
}

void check_determined(const std::vector<PersonFrame>& frames, int width, const Estimate& fit,
                      const CameraParameters& sd, const CameraFromPersonOptions& o) {
  const double change = depth_change(frames);
  if (o.focal_px <= 0 && sd.focal_px > o.max_focal_sd * fit.focal) {
    std::string why;
    const double pitch = fit.angles[0] / kDeg;
    if (std::abs(pitch) < 4) {
      why = "the camera looks almost level (pitch " + fixed(pitch, 1) +
            " degrees), so the person's upright lines barely converge";
    } else if (across_spread(frames, width) < 0.25) {
      why = "the person stays in one part of the image (their feet cover " +
            fixed(100 * across_spread(frames, width), 0) + " % of its width): walk across it too";
    } else {
      why = "the person's upright lines do not converge consistently";
    }
    throw CalibrationError("the focal length is not determined (+-" +
                           fixed(100 * sd.focal_px / fit.focal, 0) + " %): " + why +
                           "; give the focal length if it is known");
  }
  if (sd.height_m > o.max_height_sd || sd.pitch_deg > o.max_angle_sd ||
      sd.roll_deg > o.max_angle_sd) {
    const std::string spread = "height +-" + fixed(sd.height_m, 2) + " m, pitch +-" +
                               fixed(sd.pitch_deg, 1) + ", roll +-" + fixed(sd.roll_deg, 1) +
                               " degrees";
    const std::string why =
        change < 0.25 ? "the person's image height changes by only " + fixed(100 * change, 0) +
                            " %: they should walk further towards or away from the camera"
                      : "the frames do not agree on one camera (a body that bends or crouches, "
                        "a floor that is not flat, or too short a walk)";
    throw CalibrationError("the camera is not determined (" + spread + "): " + why);
  }
}

}  // namespace

double standing_height(const Model& body) {
  Kinematics kin;
  forward_kinematics(body, identity_pose(body), kin);
  double lo = INFINITY, hi = -INFINITY;
  for (size_t l = 0; l < body.links.size(); ++l) {
    for (const Eigen::Vector3d& p : {kin.joint[l], kin.tip[l]}) {
      lo = std::min(lo, p.z());
      hi = std::max(hi, p.z());
    }
  }
  return (hi - lo) / (1 - 0.4 * 0.039);
}

void camera_angles(const Eigen::Matrix3d& R, double* pitch_deg, double* roll_deg) {
  // The world's up in camera axes is R's third column.
  *pitch_deg = std::asin(std::clamp(R(2, 2), -1.0, 1.0)) / kDeg;
  *roll_deg = std::atan2(R(0, 2), -R(1, 2)) / kDeg;
}

CameraFromPerson camera_from_person(const std::vector<PersonFrame>& frames, int width, int height,
                                    const CameraFromPersonOptions& o) {
  if (!(o.height_m > 0) || !std::isfinite(o.height_m)) {
    throw CalibrationError("the person's height must be a positive number of metres");
  }
  if (width < 1 || height < 1) throw CalibrationError("the image size must be positive");
  const int n = static_cast<int>(frames.size());
  if (n < std::max(o.min_frames, 3)) {
    throw CalibrationError(std::to_string(n) +
                           " frames show an upright person with head and feet in view; at least " +
                           std::to_string(std::max(o.min_frames, 3)) + " are needed");
  }
  const double change = depth_change(frames);
  if (change < o.min_depth_change) {
    throw CalibrationError(
        "the person does not move nearer to or farther from the camera (their image height "
        "changes by " +
        fixed(100 * change, 0) + " %, at least " + fixed(100 * o.min_depth_change, 0) +
        " % is needed): the horizon is not determined; use footage where they walk towards or "
        "away from the camera");
  }
  const Setup s{frames,
                width,
                height,
                (width - 1) / 2.0,
                (height - 1) / 2.0,
                double(std::max(width, height)),
                o.heights.feet * o.height_m,
                o.heights.shoulders * o.height_m,
                o.heights.spread_m};
  const Estimate fit = best_fit(s, o);
  const CameraParameters sd = bootstrap_spread(s, fit, o);
  check_determined(frames, width, fit, sd, o);

  CameraFromPerson r;
  r.focal_fixed = o.focal_px > 0;
  r.estimate = {fit.focal, fit.angles[0] / kDeg, fit.angles[1] / kDeg, fit.height};
  r.sd = sd;
  r.depth_change = change;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& g : fit.ground) mean += g.head<2>();
  mean /= n;
  double sum2 = 0;
  int points = 0;
  for (int i = 0; i < n; ++i) {
    const PersonFrame& f = frames[i];
    double worst = 0, frame2 = 0;
    for (int k = 0; k < 2; ++k) {
      double uv[2];
      const double h = fit.height - (k == 0 ? 0.0 : fit.ground[i].z());
      project_person_point(&fit.focal, fit.angles, &h, fit.ground[i].data(),
                           k == 0 ? s.z_feet : s.z_top, s.cx, s.cy, uv);
      const double e2 =
          (Eigen::Vector2d(uv[0], uv[1]) - (k == 0 ? f.feet : f.shoulders)).squaredNorm();
      worst = std::max(worst, e2);
      frame2 += e2;
    }
    const bool inlier = std::sqrt(worst) < 3 * point_sigma(f.size);
    if (inlier) {
      sum2 += frame2;
      points += 2;
    }
    r.frames.push_back(f.frame);
    r.ground.push_back(fit.ground[i].head<2>() - mean);
    r.inlier.push_back(inlier);
  }
  r.rms_px = points > 0 ? std::sqrt(sum2 / points) : 0;

  Camera& cam = r.camera;
  cam.width = width;
  cam.height = height;
  cam.fx = cam.fy = fit.focal;
  cam.cx = s.cx;
  cam.cy = s.cy;
  const Eigen::Matrix3d R = person_camera_rotation(fit.angles);
  const Eigen::Vector3d centre(-mean.x(), -mean.y(), fit.height);
  cam.world_to_camera.setIdentity();
  cam.world_to_camera.topLeftCorner<3, 3>() = R;
  cam.world_to_camera.topRightCorner<3, 1>() = -R * centre;
  return r;
}

}  // namespace kagami
