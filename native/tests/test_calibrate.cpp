// Camera from the person: a walking person's feet and head seen through a known camera (with the
// landmarks' noise) give the camera back; a person standing still, or too few frames, are refused
// with one message; the tiny sample's real landmarks give its rendered camera.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <random>

#include "calibrate/person_camera.hpp"
#include "kagami/calibrate.hpp"
#include "kagami/shot.hpp"

namespace fs = std::filesystem;

namespace {

constexpr double kDeg = M_PI / 180;
const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny/";

// A camera at `eye` looking at `target`, turned by `roll` (radians) about its optical axis.
kagami::Camera look_at(int width, int height, double focal, const Eigen::Vector3d& eye,
                       const Eigen::Vector3d& target, double roll) {
  const Eigen::Vector3d forward = (target - eye).normalized();
  const Eigen::Vector3d right0 = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down0 = forward.cross(right0);
  // Positive roll raises the camera's right side.
  const Eigen::Vector3d right = std::cos(roll) * right0 - std::sin(roll) * down0;
  const Eigen::Vector3d down = forward.cross(right);
  kagami::Camera cam;
  cam.width = width;
  cam.height = height;
  cam.fx = cam.fy = focal;
  cam.cx = (width - 1) / 2.0;
  cam.cy = (height - 1) / 2.0;
  Eigen::Matrix3d R;
  R.row(0) = right;
  R.row(1) = down;
  R.row(2) = forward;
  cam.world_to_camera.setIdentity();
  cam.world_to_camera.topLeftCorner<3, 3>() = R;
  cam.world_to_camera.topRightCorner<3, 1>() = -R * eye;
  return cam;
}

struct Walk {
  Eigen::Vector2d from, to;  // ground positions of the first and last frame
  double sway = 0.04;        // m, side to side
  double bob = 0.02;         // m, up and down
  int frames = 60;
};

// The person's feet and shoulders points through `cam`, each with Gaussian noise of `noise` times
// the person's image height (BlazePose's landmarks: 2-3 %; each point averages several).
std::vector<kagami::PersonFrame> observe(const kagami::Camera& cam, const Walk& walk, double person,
                                         double noise, unsigned seed) {
  const kagami::PersonHeights h;
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::vector<kagami::PersonFrame> out;
  for (int i = 0; i < walk.frames; ++i) {
    const double t = walk.frames > 1 ? double(i) / (walk.frames - 1) : 0;
    Eigen::Vector2d g = walk.from + t * (walk.to - walk.from);
    const Eigen::Vector2d dir = (walk.to - walk.from).normalized();
    g += walk.sway * std::sin(2 * M_PI * i / 32.0) * Eigen::Vector2d(-dir.y(), dir.x());
    const double rise = walk.bob * std::cos(2 * M_PI * i / 16.0);  // twice per stride
    kagami::PersonFrame f;
    f.frame = i + 1;
    EXPECT_TRUE(
        cam.project(Eigen::Vector3d(g.x(), g.y(), h.feet * person), &f.feet.x(), &f.feet.y()));
    EXPECT_TRUE(cam.project(Eigen::Vector3d(g.x(), g.y(), h.shoulders * person + rise),
                            &f.shoulders.x(), &f.shoulders.y()));
    const double size = (f.shoulders - f.feet).norm();
    for (Eigen::Vector2d* p : {&f.feet, &f.shoulders}) {
      *p += noise * size * Eigen::Vector2d(gauss(rng), gauss(rng));
    }
    f.size = (f.shoulders - f.feet).norm();
    out.push_back(f);
  }
  return out;
}

void expect_camera_near(const kagami::CameraFromPerson& r, const kagami::Camera& truth,
                        double focal_share, double height_m, double angle_deg) {
  double pitch, roll;
  kagami::camera_angles(truth.world_to_camera.topLeftCorner<3, 3>(), &pitch, &roll);
  EXPECT_NEAR(r.estimate.focal_px, truth.fx, focal_share * truth.fx);
  EXPECT_NEAR(r.estimate.height_m, truth.position().z(), height_m);
  EXPECT_NEAR(r.estimate.pitch_deg, pitch, angle_deg);
  EXPECT_NEAR(r.estimate.roll_deg, roll, angle_deg);
  // The camera written agrees with the estimate it reports.
  double p2, r2;
  kagami::camera_angles(r.camera.world_to_camera.topLeftCorner<3, 3>(), &p2, &r2);
  EXPECT_NEAR(p2, r.estimate.pitch_deg, 1e-9);
  EXPECT_NEAR(r2, r.estimate.roll_deg, 1e-9);
  EXPECT_NEAR(r.camera.position().z(), r.estimate.height_m, 1e-9);
  EXPECT_EQ(r.camera.fx, r.camera.fy);
}

}  // namespace

TEST(CameraFromPerson, ModelRotationHasTheDocumentedAngles) {
  const double angles[2] = {-12 * kDeg, 3 * kDeg};
  const Eigen::Matrix3d R = kagami::calibrate::person_camera_rotation(angles);
  double pitch, roll;
  kagami::camera_angles(R, &pitch, &roll);
  EXPECT_NEAR(pitch, -12, 1e-9);
  EXPECT_NEAR(roll, 3, 1e-9);
  EXPECT_NEAR((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  // Seen from above the optical axis runs along +Y; looking down, it points below the horizon.
  EXPECT_NEAR(R(2, 0), 0, 1e-12);
  EXPECT_GT(R(2, 1), 0.9);
  EXPECT_LT(R(2, 2), 0);
  // The test's own look-at camera has the same conventions.
  const kagami::Camera c =
      look_at(640, 480, 700, {0, -4, 2}, {0, 0, 2 - 4 * std::tan(12 * kDeg)}, 3 * kDeg);
  kagami::camera_angles(c.world_to_camera.topLeftCorner<3, 3>(), &pitch, &roll);
  EXPECT_NEAR(pitch, -12, 1e-9);
  EXPECT_NEAR(roll, 3, 1e-9);
}

TEST(CameraFromPerson, RecoversTheCameraOfAWalkThroughIt) {
  // A 1.5 m high camera, 10 degrees down, 2 degrees of roll, 41 mm on a 36 mm sensor at 640 px;
  // the person walks 4.5 m diagonally across the view, from 7.5 m to 3.5 m away.
  const kagami::Camera truth = look_at(640, 480, 736, {3.5, -3.0, 1.5},
                                       {0.0, 1.5, 1.5 - 5.7 * std::tan(10 * kDeg)}, 2 * kDeg);
  Walk walk;
  walk.from = {-1.5, 3.5};
  walk.to = {1.0, -0.3};
  walk.frames = 90;
  const auto frames = observe(truth, walk, 1.75, 0.01, 7);
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.75;
  const kagami::CameraFromPerson r = kagami::camera_from_person(frames, 640, 480, o);
  expect_camera_near(r, truth, 0.05, 0.05, 0.6);
  EXPECT_EQ(r.frames.size(), frames.size());
  // The world: the person's mean ground position at the origin, the camera on the -Y side
  // looking along +Y.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& g : r.ground) mean += g;
  EXPECT_LT((mean / r.ground.size()).norm(), 1e-6);
  EXPECT_LT(r.camera.position().y(), -3);
  EXPECT_NEAR(r.camera.world_to_camera(2, 0), 0, 1e-9);
}

TEST(CameraFromPerson, TheSpreadItReportsCoversItsError) {
  // The walk sample's geometry: 2 m from 4.6 m to 3.4 m away, a camera 8 degrees down. The focal
  // length is known to a few per cent only, and the spread says so.
  const kagami::Camera truth =
      look_at(640, 480, 736, {3.1, -2.4, 1.4}, {0.2, 0.3, 1.4 - 4 * std::tan(8 * kDeg)}, 0);
  Walk walk;
  walk.from = {0.23, 1.28};
  walk.to = {0.11, -0.74};
  walk.frames = 75;
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.75;
  for (unsigned seed : {1u, 2u}) {
    const kagami::CameraFromPerson r =
        kagami::camera_from_person(observe(truth, walk, 1.75, 0.01, seed), 640, 480, o);
    EXPECT_GT(r.sd.focal_px, 0.01 * truth.fx);
    EXPECT_LT(std::abs(r.estimate.focal_px - truth.fx), 3 * r.sd.focal_px) << "seed " << seed;
    EXPECT_LT(std::abs(r.estimate.height_m - 1.4), 3 * r.sd.height_m + 0.01) << "seed " << seed;
  }
}

TEST(CameraFromPerson, RecoversAHighWideCameraLookingDown) {
  // A security camera: 3 m up, 25 degrees down, wide (84 degrees across), rolled -4 degrees.
  const kagami::Camera truth = look_at(1280, 720, 710, {0.5, -3.0, 3.0},
                                       {0, 2.0, 3.0 - 5.0 * std::tan(25 * kDeg)}, -4 * kDeg);
  Walk walk;
  walk.from = {1.8, 4.5};
  walk.to = {-1.5, 1.0};
  walk.frames = 80;
  const auto frames = observe(truth, walk, 1.62, 0.015, 11);
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.62;
  const kagami::CameraFromPerson r = kagami::camera_from_person(frames, 1280, 720, o);
  expect_camera_near(r, truth, 0.03, 0.05, 0.5);
}

TEST(CameraFromPerson, AKnownFocalLengthIsKept) {
  const kagami::Camera truth =
      look_at(640, 480, 736, {3.1, -2.4, 1.4}, {0.2, 0.3, 1.4 - 4 * std::tan(8 * kDeg)}, 0);
  Walk walk;
  walk.from = {0.23, 1.28};
  walk.to = {0.11, -0.74};
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.75;
  o.focal_px = 736;
  const kagami::CameraFromPerson r =
      kagami::camera_from_person(observe(truth, walk, 1.75, 0.012, 3), 640, 480, o);
  EXPECT_TRUE(r.focal_fixed);
  EXPECT_EQ(r.estimate.focal_px, 736);
  expect_camera_near(r, truth, 1e-12, 0.04, 0.4);
}

TEST(CameraFromPerson, RefusesAPersonStandingStill) {
  const kagami::Camera truth =
      look_at(640, 480, 736, {3.1, -2.4, 1.4}, {0, 1.0, 1.4 - 4.5 * std::tan(8 * kDeg)}, 0);
  Walk walk;  // shifting from foot to foot on one spot
  walk.from = {0.0, 1.0};
  walk.to = {0.05, 1.02};
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.75;
  try {
    kagami::camera_from_person(observe(truth, walk, 1.75, 0.012, 5), 640, 480, o);
    FAIL() << "a person standing still was not refused";
  } catch (const kagami::CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("does not move nearer to or farther"), std::string::npos)
        << e.what();
  }
}

TEST(CameraFromPerson, RefusesALevelCameraUnlessTheFocalLengthIsGiven) {
  // Level: upright lines stay parallel in the image and the focal length has no effect on them.
  const kagami::Camera truth = look_at(640, 480, 736, {3.1, -2.4, 1.0}, {0.2, 0.3, 1.0}, 0);
  Walk walk;
  walk.from = {0.23, 1.28};
  walk.to = {0.11, -0.74};
  const auto frames = observe(truth, walk, 1.75, 0.012, 9);
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.75;
  try {
    kagami::camera_from_person(frames, 640, 480, o);
    FAIL() << "a level camera's focal length was reported as determined";
  } catch (const kagami::CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("focal length is not determined"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("almost level"), std::string::npos) << e.what();
  }
  o.focal_px = 736;
  const kagami::CameraFromPerson r = kagami::camera_from_person(frames, 640, 480, o);
  expect_camera_near(r, truth, 1e-12, 0.08, 1.0);
}

TEST(CameraFromPerson, RefusesTooFewFrames) {
  const kagami::Camera truth =
      look_at(640, 480, 736, {3.1, -2.4, 1.4}, {0, 1.0, 1.4 - 4.5 * std::tan(8 * kDeg)}, 0);
  Walk walk;
  walk.from = {-1.4, 3.0};
  walk.to = {0.9, 0.2};
  walk.frames = 6;
  kagami::CameraFromPersonOptions o;
  o.height_m = 1.75;
  EXPECT_THROW(kagami::camera_from_person(observe(truth, walk, 1.75, 0.012, 5), 640, 480, o),
               kagami::CalibrationError);
}

TEST(CameraFromPerson, StandingHeightOfABody) {
  EXPECT_NEAR(kagami::standing_height(kagami::default_body(1.75, 70)), 1.75, 1e-9);
  EXPECT_NEAR(kagami::standing_height(kagami::default_body(1.62, 55)), 1.62, 1e-9);
  // The samples' body (MakeHuman's, 1.664 m from sole to crown).
  const kagami::Shot tiny = kagami::load_shot(kTiny + "shot.json");
  EXPECT_NEAR(kagami::standing_height(tiny.body), 1.664, 0.01);
}

namespace {

// The tiny sample's landmarks as the pass finds them without keys (the detector, then the previous
// frame), stored: the `full` model on samples/tiny/footage.mp4, rounded to 0.01 px.
kagami::Landmarks tiny_landmarks() {
  return kagami::read_landmarks(std::string(KAGAMI_SOURCE_DIR) +
                                "/native/tests/data/tiny_landmarks.json");
}

}  // namespace

TEST(CameraFromPerson, TinySampleLandmarksGiveItsCameraWhenTheFocalLengthIsKnown) {
  const kagami::Shot tiny = kagami::load_shot(kTiny + "shot.json");
  const kagami::PersonSelection sel = kagami::person_frames(tiny_landmarks(), 320, 240, 1, 24);
  EXPECT_EQ(sel.total, 24);
  EXPECT_GE(sel.frames.size(), 20u);
  kagami::CameraFromPersonOptions o;
  o.height_m = kagami::standing_height(tiny.body);
  // Its 24 frames (0.8 s, a 0.9 m approach in one part of the image) do not fix the focal
  // length, and the answer says so.
  try {
    kagami::camera_from_person(sel.frames, 320, 240, o);
    FAIL() << "the tiny sample's focal length was reported as determined";
  } catch (const kagami::CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("focal length is not determined"), std::string::npos)
        << e.what();
  }
  o.focal_px = tiny.camera.fx;
  const kagami::CameraFromPerson r = kagami::camera_from_person(sel.frames, 320, 240, o);
  double pitch, roll;
  kagami::camera_angles(tiny.camera.world_to_camera.topLeftCorner<3, 3>(), &pitch, &roll);
  EXPECT_NEAR(r.estimate.height_m, tiny.camera.position().z(), 0.05);
  EXPECT_NEAR(r.estimate.pitch_deg, pitch, 1.5);
  EXPECT_NEAR(r.estimate.roll_deg, roll, 1.0);
}

TEST(CameraFromPerson, FromFootageReusesALandmarksFileOfThatFootageOnly) {
  const kagami::Shot tiny = kagami::load_shot(kTiny + "shot.json");
  kagami::Landmarks l = tiny_landmarks();
  l.footage = kagami::footage_identity(tiny);
  const fs::path dir = fs::temp_directory_path() / ("kagami_camera_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string file = (dir / "tiny.landmarks.json").string();
  kagami::write_landmarks(file, l);

  kagami::CameraFromFootageOptions o;
  o.footage = tiny.footage_path;
  o.landmarks = file;
  o.camera.height_m = kagami::standing_height(tiny.body);
  o.camera.focal_px = tiny.camera.fx;
  const kagami::CameraFromFootage run = kagami::camera_from_footage(o);
  EXPECT_TRUE(run.landmarks_reused);
  EXPECT_EQ(run.frame_begin, 1);
  EXPECT_EQ(run.frame_end, 24);
  EXPECT_EQ(run.width, 320);
  const nlohmann::json doc = kagami::camera_from_person_to_json(run, o.camera);
  EXPECT_EQ(doc["format"], "kagami-camera/1");
  const kagami::Camera cam = kagami::camera_from_json(doc["camera"], "camera");
  EXPECT_NEAR(cam.position().z(), run.result.estimate.height_m, 1e-9);
  EXPECT_EQ(doc["track"].size(), run.result.frames.size());

  // Frames outside the footage, and landmarks of another footage: one message each.
  o.frame_begin = 20;
  o.frame_end = 30;
  EXPECT_THROW(kagami::camera_from_footage(o), kagami::CalibrationError);
  o.frame_begin = 0;
  o.frame_end = -1;
  l.footage.path = "/elsewhere/footage.mp4";
  kagami::write_landmarks(file, l);
  try {
    kagami::camera_from_footage(o);
    FAIL() << "landmarks of another footage were used";
  } catch (const kagami::LandmarksError& e) {
    EXPECT_NE(std::string(e.what()).find("made from the footage '/elsewhere/footage.mp4'"),
              std::string::npos)
        << e.what();
  }
  fs::remove_all(dir);
}
