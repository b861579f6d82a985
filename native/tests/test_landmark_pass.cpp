// The landmark pass with the built models: on the tiny sample its landmarks lie on the projected
// true joints, the detector finds the person, frames with no person get none, cancel stops it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>

#include "../src/landmarks/blazepose.hpp"
#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/motion.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;

// A build configured without the models (-DKAGAMI_LANDMARK_MODELS=OFF) skips these tests.
#ifdef KAGAMI_NO_LANDMARK_MODELS
#define SKIP_WITHOUT_MODELS() GTEST_SKIP() << "built without the landmark models"
#else
#define SKIP_WITHOUT_MODELS() (void)0
#endif

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny/";

kagami::Motion tiny_truth(const kagami::Shot& shot) {
  return kagami::motion_from_json(shot.body, kagami::read_json_file(kTiny + "truth.json"),
                                  "truth.json");
}

Eigen::Vector2d projected(const kagami::Shot& shot, const Eigen::Vector3d& p) {
  Eigen::Vector2d uv;
  EXPECT_TRUE(shot.camera.project(p, &uv.x(), &uv.y()));
  return uv;
}

// Tiny frames 1-3 followed by three black frames, as an image sequence, keyed at 1 and 6.
kagami::Shot person_then_blank(const fs::path& dir) {
  fs::create_directories(dir / "frames");
  const kagami::Shot tiny = kagami::load_shot(kTiny + "shot.json");
  kagami::for_each_footage_image(
      tiny.footage_path, tiny.first_frame, 1, 3, nullptr, [&](int frame, const cv::Mat& image) {
        cv::imwrite(kagami::sequence_file((dir / "frames/%04d.png").string(), frame), image);
      });
  const cv::Mat black(tiny.camera.height, tiny.camera.width, CV_8UC3, cv::Scalar::all(0));
  for (int frame = 4; frame <= 6; ++frame) {
    cv::imwrite(kagami::sequence_file((dir / "frames/%04d.png").string(), frame), black);
  }
  nlohmann::json doc = kagami::read_json_file(kTiny + "shot.json");
  doc["footage"] = "frames/%04d.png";
  doc["frames"] = {1, 6};
  doc["keyframes"] = {doc["keyframes"][0], doc["keyframes"][1]};
  doc["keyframes"][1]["frame"] = 6;
  std::ofstream((dir / "shot.json").string()) << doc.dump();
  return kagami::load_shot((dir / "shot.json").string());
}

}  // namespace

TEST(LandmarkPass, TinyLandmarksLieOnTheProjectedJoints) {
  SKIP_WITHOUT_MODELS();
  const kagami::Shot shot = kagami::load_shot(kTiny + "shot.json");
  const kagami::Motion truth = tiny_truth(shot);
  kagami::LandmarkOptions options;
  int calls = 0;
  options.progress = [&](const kagami::LandmarkProgress&) { ++calls; };
  const kagami::Landmarks lm = kagami::run_landmarks(shot, options);
  ASSERT_EQ(static_cast<int>(lm.frames.size()), shot.frame_end - shot.frame_begin + 1);
  EXPECT_GT(calls, 2);
  const std::vector<kagami::LandmarkJoint> joints = kagami::landmark_joints(shot.body);
  ASSERT_EQ(joints.size(), 14u);
  double sum = 0;
  int n = 0;
  for (const kagami::LandmarkFrame& f : lm.frames) {
    ASSERT_EQ(f.points.size(), 33u) << "frame " << f.frame;
    EXPECT_GT(f.score, 0.9) << "frame " << f.frame;
    EXPECT_EQ(f.source, kagami::CropSource::Keys) << "frame " << f.frame;
    kagami::Kinematics kin;
    kagami::forward_kinematics(shot.body, truth.find(f.frame)->pose, kin);
    double frame_sum = 0;
    for (const kagami::LandmarkJoint& j : joints) {
      const Eigen::Vector2d t = projected(shot, j.tip ? kin.tip[j.link] : kin.joint[j.link]);
      frame_sum += (f.points[j.landmark].image.head<2>() - t).norm();
    }
    EXPECT_LT(frame_sum / joints.size(), 20.0) << "frame " << f.frame;
    sum += frame_sum;
    n += static_cast<int>(joints.size());
  }
  // Measured 6.0 px (person ~150 px tall at 320x240); a crop off by a fifth of its size or
  // left and right confused gives well over 10.
  EXPECT_LT(sum / n, 9.0);
  EXPECT_EQ(lm.report["sources"]["keys"], 24);
}

// Mean 2-D distance (px) of the mapped landmarks to the projected true joints over the frames.
double mean_error(const kagami::Shot& shot, const kagami::Motion& truth,
                  const kagami::Landmarks& lm) {
  const std::vector<kagami::LandmarkJoint> joints = kagami::landmark_joints(shot.body);
  double sum = 0;
  int n = 0;
  for (const kagami::LandmarkFrame& f : lm.frames) {
    if (f.points.empty()) continue;
    kagami::Kinematics kin;
    kagami::forward_kinematics(shot.body, truth.find(f.frame)->pose, kin);
    for (const kagami::LandmarkJoint& j : joints) {
      const Eigen::Vector2d t = projected(shot, j.tip ? kin.tip[j.link] : kin.joint[j.link]);
      sum += (f.points[j.landmark].image.head<2>() - t).norm();
      ++n;
    }
  }
  return sum / n;
}

TEST(LandmarkPass, KeysOffThePersonAreFollowedToIt) {
  SKIP_WITHOUT_MODELS();
  // The tiny sample's first nine frames keyed 0.6 m to the side of where the person is (a
  // quarter of the crop): the network's own crops lead back to the person.
  nlohmann::json doc = kagami::read_json_file(kTiny + "shot.json");
  doc["footage"] = kTiny + "footage.mp4";
  doc["frames"] = {1, 9};
  doc["keyframes"] = {doc["keyframes"][0], doc["keyframes"][1]};
  for (auto& key : doc["keyframes"])
    key["root_position"][0] = key["root_position"][0].get<double>() + 0.6;
  const kagami::Shot shot = kagami::shot_from_json(doc, kTiny + "off.json");
  kagami::LandmarkOptions options;
  options.threads = 1;
  const kagami::Landmarks lm = kagami::run_landmarks(shot, options);
  EXPECT_GT(lm.report["refined_keyed_frames"].get<int>(), 0);
  // Measured 5.2 px; on the whole clip so keyed 5.8, and 10.9 when the keyed crops were
  // taken as they were (their worst frames 20-24 px).
  EXPECT_LT(mean_error(shot, tiny_truth(shot), lm), 8.0);
}

TEST(LandmarkPass, FramesOutsideTheKeysAreTrackedFromTheirNeighbours) {
  SKIP_WITHOUT_MODELS();
  // Keys at 9 and 17 only: frames 1-8 are tracked backwards from 9, 18-24 forwards from 17.
  nlohmann::json doc = kagami::read_json_file(kTiny + "shot.json");
  doc["footage"] = kTiny + "footage.mp4";
  doc["keyframes"] = {doc["keyframes"][1], doc["keyframes"][2]};
  const kagami::Shot shot = kagami::shot_from_json(doc, kTiny + "middle.json");
  const kagami::Landmarks lm = kagami::run_landmarks(shot, kagami::LandmarkOptions());
  for (const kagami::LandmarkFrame& f : lm.frames) {
    const bool keyed = f.frame >= 9 && f.frame <= 17;
    EXPECT_EQ(f.source, keyed ? kagami::CropSource::Keys : kagami::CropSource::Previous)
        << "frame " << f.frame;
  }
  // Measured 5.8 px (6.0 with every frame keyed).
  EXPECT_LT(mean_error(shot, tiny_truth(shot), lm), 9.0);
}

TEST(LandmarkPass, DetectorFindsThePerson) {
  SKIP_WITHOUT_MODELS();
  const kagami::Shot shot = kagami::load_shot(kTiny + "shot.json");
  const kagami::Motion truth = tiny_truth(shot);
  const kagami::LandmarkModels models = kagami::find_landmark_models("", "full");
  kagami::blazepose::PoseDetector detector(models.detector);
  cv::Mat image;
  kagami::for_each_footage_image(shot.footage_path, shot.first_frame, 12, 12, nullptr,
                                 [&](int, const cv::Mat& m) { image = m.clone(); });
  const std::vector<kagami::blazepose::Detection> found = detector.detect(image, 0.5);
  ASSERT_EQ(found.size(), 1u);
  kagami::Kinematics kin;
  kagami::forward_kinematics(shot.body, truth.find(12)->pose, kin);
  const Eigen::Vector2d hips = projected(
      shot, 0.5 * (kin.joint[shot.body.find("thigh_l")] + kin.joint[shot.body.find("thigh_r")]));
  const double height = (projected(shot, kin.tip[shot.body.find("head")]) -
                         projected(shot, kin.joint[shot.body.find("foot_l")]))
                            .norm();
  EXPECT_LT((found[0].hip_centre - hips).norm(), 0.1 * height);
  // The crop holds the whole person: its side is about 1.2-2 heights.
  EXPECT_GT(found[0].crop.size, 1.0 * height);
  EXPECT_LT(found[0].crop.size, 2.5 * height);
}

TEST(LandmarkPass, FramesWithoutAPersonGetNoLandmarks) {
  SKIP_WITHOUT_MODELS();
  const fs::path dir = kagami_test::per_test_dir("kagami-landmark-blank-");
  const kagami::Shot shot = person_then_blank(dir);
  kagami::LandmarkOptions options;
  options.threads = 1;  // one network to load: the test is about the frames, not the speed
  const kagami::Landmarks lm = kagami::run_landmarks(shot, options);
  ASSERT_EQ(lm.frames.size(), 6u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(lm.frames[i].points.size(), 33u) << "frame " << i + 1;
    EXPECT_GT(lm.frames[i].score, 0.5);
  }
  for (int i = 3; i < 6; ++i) {
    EXPECT_TRUE(lm.frames[i].points.empty()) << "frame " << i + 1;
    EXPECT_EQ(lm.frames[i].score, 0.0);
    EXPECT_EQ(lm.frames[i].source, kagami::CropSource::None);
  }
  EXPECT_EQ(lm.report["no_person_frames"], nlohmann::json({4, 5, 6}));
  EXPECT_GE(lm.report["detector_runs"].get<int>(), 3);
  // Such a file is written, read back and fresh.
  const std::string path = (dir / "landmarks.json").string();
  kagami::write_landmarks(path, lm);
  const kagami::Landmarks read =
      kagami::read_fresh_landmarks(path, shot, kagami::find_landmark_models("", "full"));
  EXPECT_TRUE(read.frames[4].points.empty());
  EXPECT_EQ(read.frames[0].points.size(), 33u);
  // The command line reports them and goes on.
  std::string err;
  const int status =
      kagami_test::run_command(std::string(KAGAMI_BUILD_DIR) + "/kagami-landmarks " + shot.path +
                                   " -o " + (dir / "cli.json").string() + " --quiet --threads 1",
                               (dir / "stderr.txt").string(), &err);
  EXPECT_EQ(status, 0);
  EXPECT_EQ(err, "note: no person found on frames 4-6 (score 0, no landmarks)\n");
  fs::remove_all(dir);
}

TEST(LandmarkPass, CancelStopsThePassAndNothingIsWritten) {
  SKIP_WITHOUT_MODELS();
  const fs::path dir = kagami_test::per_test_dir("kagami-landmark-cancel-");
  const kagami::Shot shot = person_then_blank(dir);
  std::atomic<bool> cancel{false};
  kagami::LandmarkOptions options;
  options.threads = 1;
  options.cancel = &cancel;
  options.progress = [&](const kagami::LandmarkProgress& p) {
    if (p.stage == "landmarks") cancel = true;
  };
  EXPECT_THROW(kagami::run_landmarks(shot, options), kagami::Cancelled);
  fs::remove_all(dir);
}

TEST(LandmarkPass, NetworksAreCutToTheOutputsThePassReads) {
  SKIP_WITHOUT_MODELS();
  const kagami::LandmarkModels models = kagami::find_landmark_models("", "lite");
  std::ifstream in(models.landmark, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string pruned = kagami::blazepose::prune_onnx(bytes, {195, 1, 117});
  EXPECT_LT(pruned.size(), bytes.size());
  cv::dnn::Net net = cv::dnn::readNetFromONNX(pruned.data(), pruned.size());
  EXPECT_EQ(net.getUnconnectedOutLayersNames().size(), 3u);
  // What is not such a graph is left as it is.
  EXPECT_EQ(kagami::blazepose::prune_onnx("not a model", {195}), "not a model");
  EXPECT_EQ(kagami::blazepose::prune_onnx(bytes, {195, 2}), bytes);
}
