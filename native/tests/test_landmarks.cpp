// The landmark pass and the kagami-landmarks/1 file: crop geometry, the detector's anchors, the
// file's round trip and refusals, the pass on the tiny sample against its truth, frames with no
// person, cancellation and the missing-model message.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "../src/landmarks/blazepose.hpp"
#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/motion.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;
using kagami::blazepose::crop_from_points;
using kagami::blazepose::crop_to_image;

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny/";

kagami::LandmarkFrame person_frame(int frame) {
  kagami::LandmarkFrame f;
  f.frame = frame;
  f.score = 0.97;
  f.source = kagami::CropSource::Previous;
  f.crop.centre = {160.25, 120.5};
  f.crop.size = 180.125;
  f.crop.rotation = -0.125;
  for (int i = 0; i < kagami::kLandmarkCount; ++i) {
    kagami::Landmark l;
    l.image = {100.5 + i, 50.25 + 2 * i, -3.5 * i};
    l.world = {0.01 * i, -0.02 * i, 0.5};
    l.visibility = 0.5 + 0.01 * i;
    l.presence = 0.25;
    f.points.push_back(l);
  }
  return f;
}

// The tiny sample's landmarks as the pass would record them, with stand-in model identities.
kagami::Landmarks made_for(const kagami::Shot& shot, const kagami::LandmarkModels& models) {
  kagami::Landmarks l;
  l.footage = kagami::footage_identity(shot);
  l.frame_begin = shot.frame_begin;
  l.frame_end = shot.frame_end;
  l.model = kagami::model_identity(models.landmark);
  l.detector = kagami::model_identity(models.detector);
  for (int f = shot.frame_begin; f <= shot.frame_end; ++f) {
    if (f % 2) {
      l.frames.push_back(person_frame(f));
    } else {
      kagami::LandmarkFrame none;
      none.frame = f;
      l.frames.push_back(none);
    }
  }
  return l;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

void write_file(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace

TEST(LandmarkCrop, FromPointsIsMediaPipes) {
  // Upright: the extent point straight above the hips, 100 px away.
  const kagami::Crop up = crop_from_points({100, 200}, {100, 100});
  EXPECT_DOUBLE_EQ(up.size, 250);
  EXPECT_NEAR(up.rotation, 0, 1e-12);
  EXPECT_TRUE(crop_to_image(up, 128, 128, 256).isApprox(Eigen::Vector2d(100, 200)));
  EXPECT_TRUE(crop_to_image(up, 128, 0, 256).isApprox(Eigen::Vector2d(100, 75)));
  // Lying with the head to the right: the crop's top is the image's right.
  const kagami::Crop side = crop_from_points({100, 200}, {180, 200});
  EXPECT_NEAR(side.rotation, M_PI / 2, 1e-12);
  EXPECT_TRUE(crop_to_image(side, 128, 0, 256).isApprox(Eigen::Vector2d(200, 200)));
  // The warp's map of input pixel centres agrees with the point map.
  const cv::Matx23d a = kagami::blazepose::crop_affine(side, 256);
  const Eigen::Vector2d p = crop_to_image(side, 10.5, 20.5, 256);
  EXPECT_NEAR(a(0, 0) * 10 + a(0, 1) * 20 + a(0, 2), p.x(), 1e-9);
  EXPECT_NEAR(a(1, 0) * 10 + a(1, 1) * 20 + a(1, 2), p.y(), 1e-9);
}

TEST(LandmarkDetector, AnchorsAreThePoseDetectorsSsdGrid) {
  const std::vector<Eigen::Vector2d> anchors = kagami::blazepose::pose_detector_anchors();
  ASSERT_EQ(anchors.size(), 2254u);  // 28x28x2 + 14x14x2 + 7x7x6
  EXPECT_TRUE(anchors[0].isApprox(Eigen::Vector2d(0.5 / 28, 0.5 / 28)));
  EXPECT_TRUE(anchors[1].isApprox(anchors[0]));
  EXPECT_TRUE(anchors[1568].isApprox(Eigen::Vector2d(0.5 / 14, 0.5 / 14)));
  EXPECT_TRUE(anchors.back().isApprox(Eigen::Vector2d(6.5 / 7, 6.5 / 7)));
}

TEST(LandmarkHash, Sha256OfKnownMessages) {
  EXPECT_EQ(kagami::blazepose::sha256_hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(kagami::blazepose::sha256_hex(std::string(1000, 'a')),
            "41edece42d63e8d9bf515a9ba6932e1c20cbc9f5a5d134645adb5db1b9737ea3");
}

class LandmarksFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = kagami_test::per_test_dir("kagami-landmarks-");
    models_.landmark = (dir_ / "pose_landmark_full.onnx").string();
    models_.detector = (dir_ / "pose_detection.onnx").string();
    write_file(models_.landmark, "a stand-in landmark model");
    write_file(models_.detector, "a stand-in detector");
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
  kagami::LandmarkModels models_;
};

TEST_F(LandmarksFile, RoundTrip) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "shot.json");
  const kagami::Landmarks made = made_for(shot, models_);
  const std::string path = (dir_ / "landmarks.json").string();
  kagami::write_landmarks(path, made);
  const kagami::Landmarks read = kagami::read_landmarks(path);
  EXPECT_EQ(read.footage.path, made.footage.path);
  EXPECT_EQ(read.footage.mtime_ns, made.footage.mtime_ns);
  EXPECT_EQ(read.model.sha256, made.model.sha256);
  ASSERT_EQ(read.frames.size(), made.frames.size());
  const kagami::LandmarkFrame& a = made.frames[0];
  const kagami::LandmarkFrame& b = read.frames[0];
  EXPECT_EQ(b.source, kagami::CropSource::Previous);
  EXPECT_DOUBLE_EQ(b.crop.size, a.crop.size);
  EXPECT_TRUE(b.points[32].image.isApprox(a.points[32].image, 1e-6));
  EXPECT_TRUE(b.points[32].world.isApprox(a.points[32].world, 1e-6));
  EXPECT_NEAR(b.points[32].visibility, a.points[32].visibility, 1e-4);
  EXPECT_TRUE(read.frames[1].points.empty());
  EXPECT_EQ(read.frames[1].source, kagami::CropSource::None);
  EXPECT_EQ(read.find(shot.frame_end)->frame, shot.frame_end);
  EXPECT_EQ(read.find(shot.frame_end + 1), nullptr);
  EXPECT_TRUE(kagami::landmarks_staleness(read, shot, models_, path).empty());
  for (const auto& entry : fs::directory_iterator(dir_)) {  // nothing left beside it
    EXPECT_EQ(entry.path().string().find(".part"), std::string::npos) << entry.path();
  }
}

TEST_F(LandmarksFile, ReaderGivesOneClearErrorPerProblem) {
  const kagami::Shot shot = kagami::load_shot(kTiny + "shot.json");
  const nlohmann::json good = kagami::landmarks_to_json(made_for(shot, models_));
  auto error = [&](const std::function<void(nlohmann::json&)>& change) {
    nlohmann::json doc = good;
    change(doc);
    return error_of([&] { kagami::landmarks_from_json(doc, "lm.json"); });
  };
  EXPECT_EQ(error([](nlohmann::json& d) { d["format"] = "kagami-landmarks/2"; }),
            "lm.json: format: \"kagami-landmarks/2\" is not \"kagami-landmarks/1\" (another "
            "version?)");
  EXPECT_EQ(error([](nlohmann::json& d) {
              d["frames"][0]["points"][5] = {1, 2, 3, 4};
            }),
            "lm.json: frames[0].points[5]: must be an array of 5 numbers, got [1,2,3,4]");
  EXPECT_EQ(error([](nlohmann::json& d) { d["frames"].erase(3); }),
            "lm.json: frames: must hold one entry per frame of the range (24)");
  EXPECT_EQ(error([](nlohmann::json& d) { d["frames"][2]["source"] = "guess"; }),
            "lm.json: frames[2].source: must be \"keys\", \"previous\", \"detector\" or "
            "\"none\", got \"guess\"");
  EXPECT_EQ(error([](nlohmann::json& d) { d["footage"].erase("mtime_ns"); }),
            "lm.json: footage.mtime_ns: is missing");
  const std::string path = (dir_ / "broken.json").string();
  write_file(path, "{\"format\": ");
  EXPECT_NE(error_of([&] { kagami::read_landmarks(path); }).find("not valid JSON"),
            std::string::npos);
}

TEST_F(LandmarksFile, StaleFilesNameTheirProblem) {
  const kagami::Shot tiny = kagami::load_shot(kTiny + "shot.json");
  const kagami::Landmarks made = made_for(tiny, models_);
  const kagami::Shot walk =
      kagami::load_shot(std::string(KAGAMI_SOURCE_DIR) + "/samples/walk/shot.json");
  const std::vector<std::string> other = kagami::landmarks_staleness(made, walk, models_, "lm");
  ASSERT_EQ(other.size(), 3u);  // footage, frame size, range
  EXPECT_EQ(other[0].rfind("lm: made from the footage '", 0), 0u) << other[0];
  EXPECT_NE(other[1].find("320x240 frames, the footage's are 640x480"), std::string::npos);
  EXPECT_EQ(other[2], "lm: covers frames [1, 24], the shot's range is [1, 75]");

  kagami::Shot shorter = tiny;
  shorter.frame_end = 20;
  const auto range = kagami::landmarks_staleness(made, shorter, models_, "lm");
  ASSERT_EQ(range.size(), 1u);
  EXPECT_EQ(range[0], "lm: covers frames [1, 24], the shot's range is [1, 20]");

  write_file(models_.landmark, "another landmark model");
  const auto model = kagami::landmarks_staleness(made, tiny, models_, "lm");
  ASSERT_EQ(model.size(), 1u);
  EXPECT_EQ(model[0].rfind("lm: made with the model pose_landmark_full.onnx (", 0), 0u);

  // The same footage file, changed since.
  fs::copy_file(tiny.footage_path, dir_ / "footage.mp4");
  kagami::Shot copy = tiny;
  copy.footage_path = (dir_ / "footage.mp4").string();
  write_file(models_.landmark, "a stand-in landmark model");
  const kagami::Landmarks of_copy = made_for(copy, models_);
  fs::last_write_time(copy.footage_path,
                      fs::last_write_time(copy.footage_path) + std::chrono::seconds(5));
  const auto changed = kagami::landmarks_staleness(of_copy, copy, models_, "lm");
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_NE(changed[0].find("changed since"), std::string::npos) << changed[0];
  const std::string path = (dir_ / "landmarks.json").string();
  kagami::write_landmarks(path, of_copy);
  EXPECT_EQ(error_of([&] { kagami::read_fresh_landmarks(path, copy, models_); }),
            path + ": " + changed[0].substr(4));
}

TEST(LandmarkModels, MissingModelNamesTheBuildStep) {
  const fs::path dir = kagami_test::per_test_dir("kagami-landmark-models-");
  const std::string message = error_of([&] { kagami::find_landmark_models(dir.string(), "full"); });
  EXPECT_EQ(message.rfind("the landmark model '" + (dir / "pose_landmark_full.onnx").string() +
                              "' is missing: the build makes",
                          0),
            0u)
      << message;
  EXPECT_NE(message.find("cmake --build build"), std::string::npos);
  EXPECT_EQ(error_of([&] { kagami::find_landmark_models(dir.string(), "huge"); }),
            "model: 'huge' is not lite, full or heavy");
  // The command line says the same in one line, exits 1 and writes nothing.
  std::string err;
  const std::string out = (dir / "lm.json").string();
  const int status =
      kagami_test::run_command(std::string(KAGAMI_BUILD_DIR) + "/kagami-landmarks " + kTiny +
                                   "shot.json -o " + out + " --models " + dir.string() + " --quiet",
                               (dir / "stderr.txt").string(), &err);
  EXPECT_EQ(status, 1);
  EXPECT_EQ(err, message + "\n");
  EXPECT_FALSE(fs::exists(out));
  fs::remove_all(dir);
}

TEST(LandmarkCommandLine, BadShotAndUnreadableFootageGetOneLine) {
  const fs::path dir = kagami_test::per_test_dir("kagami-landmark-cli-");
  nlohmann::json doc = kagami::read_json_file(kTiny + "shot.json");
  doc["footage"] = "notes.txt";
  write_file(dir / "notes.txt", "not a video");
  write_file(dir / "unreadable.json", doc.dump());
  doc["footage"] = kTiny + "footage.mp4";
  doc["keyframes"][1]["frame"] = 99;
  write_file(dir / "bad.json", doc.dump());
  const std::string out = (dir / "lm.json").string();
  auto run = [&](const std::string& shot, std::string* err) {
    return kagami_test::run_command(std::string(KAGAMI_BUILD_DIR) + "/kagami-landmarks " +
                                        (dir / shot).string() + " -o " + out + " --quiet",
                                    (dir / "stderr.txt").string(), err);
  };
  std::string err;
  EXPECT_EQ(run("unreadable.json", &err), 1);
  EXPECT_EQ(err, (dir / "unreadable.json").string() + ": footage: '" +
                     (dir / "notes.txt").string() +
                     "' is not a video OpenCV can read (damaged, truncated or not a video)\n");
  EXPECT_EQ(run("bad.json", &err), 1);
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find("keyframes"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
  fs::remove_all(dir);
}
