// Footage timing on video made at test time with ffmpeg: a variable-rate clip (images kept from a
// 60 fps source at uneven steps, each drawn with its source frame's number as a bit pattern) is
// probed as variable-rate with the right counts and times, its constant-rate copy shows the
// image nearest each frame's time, a cancelled copy leaves nothing, and a shot whose
// footage_frames disagrees with the decoded count is refused with both counts named.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "kagami/footage_timing.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "kagami/solver.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";
constexpr int kSourceFrames = 120;  // the 60 fps source: 2 s
constexpr int kBits = 7;

// Source frame k drawn as 7 black/white blocks (its bits, most significant first) on grey.
cv::Mat pattern_image(int k) {
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar(128, 128, 128));
  for (int b = 0; b < kBits; ++b) {
    const bool one = (k >> (kBits - 1 - b)) & 1;
    cv::rectangle(image, cv::Rect(10 + 20 * b, 30, 20, 60),
                  one ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0), cv::FILLED);
  }
  return image;
}

// The source frame number an image shows (-1: no pattern).
int read_pattern(const cv::Mat& image) {
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  int k = 0;
  for (int b = 0; b < kBits; ++b) {
    const double v = cv::mean(grey(cv::Rect(15 + 20 * b, 45, 10, 30)))[0];
    if (v > 80 && v < 176) return -1;
    k = 2 * k + (v >= 176);
  }
  return k;
}

// The source frames the variable-rate clip keeps: steps of 1-4 source frames (16.7-66.7 ms),
// 10 images every 20 source frames: 30 fps on average.
std::vector<int> kept_ticks() {
  const int steps[] = {2, 2, 1, 3, 2, 4, 1, 1, 2, 2};
  std::vector<int> ticks = {0};
  for (int i = 0; ticks.back() + steps[i % 10] < kSourceFrames; ++i) {
    ticks.push_back(ticks.back() + steps[i % 10]);
  }
  return ticks;
}

class FootageTimingTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = kagami_test::per_test_dir("kagami-test-timing-"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // The variable-rate clip: the source's kept frames with their own times (-fps_mode vfr).
  std::string write_vfr_clip() const {
    fs::create_directories(dir_ / "source");
    for (int k = 0; k < kSourceFrames; ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "source/%03d.png", k);
      cv::imwrite(path(name), pattern_image(k));
    }
    std::string select;
    for (int t : kept_ticks())
      select += (select.empty() ? "" : "+") + ("eq(n\\," + std::to_string(t) + ")");
    const std::string out = path("vfr.mp4");
    const std::string command =
        "ffmpeg -nostdin -hide_banner -loglevel error -y -framerate 60 -i '" +
        path("source/%03d.png") + "' -vf \"select='" + select +
        "'\" -fps_mode vfr -c:v libx264 -crf 12 -pix_fmt yuv420p '" + out + "'";
    std::string err;
    EXPECT_EQ(kagami_test::run_command(command, path("ffmpeg.txt"), &err), 0) << err;
    return out;
  }

  fs::path dir_;
};

TEST_F(FootageTimingTest, VariableRateClipIsProbedAsVariable) {
  const std::string clip = write_vfr_clip();
  const std::vector<int> ticks = kept_ticks();
  ASSERT_EQ(ticks.size(), 60u);
  const kagami::FootageTiming t = kagami::probe_footage_timing(clip, 1);
  EXPECT_FALSE(t.image_sequence);
  EXPECT_EQ(t.width, 160);
  EXPECT_EQ(t.height, 120);
  EXPECT_EQ(t.decoded_count, 60);
  ASSERT_EQ(t.timestamps.size(), 60u);
  // Every image's time is its source frame's (B-frames' last images estimated: within 20 ms).
  for (size_t i = 0; i < ticks.size(); ++i) {
    const double tolerance = int(i) >= t.decoded_count - t.untimed_tail ? 0.02 : 0.002;
    EXPECT_NEAR(t.timestamps[i], ticks[i] / 60.0, tolerance) << "image " << i;
  }
  EXPECT_LE(t.untimed_tail, 4);
  EXPECT_NEAR(t.min_step, 1 / 60.0, 0.002);
  EXPECT_NEAR(t.max_step, 4 / 60.0, 0.02);
  EXPECT_NEAR(t.mean_fps, 30.0, 0.5);
  EXPECT_TRUE(t.variable_rate);
  EXPECT_NE(t.variable_reason.find("steps between images"), std::string::npos) << t.variable_reason;
  EXPECT_EQ(kagami::conform_rate(t.mean_fps), 30.0);
}

TEST_F(FootageTimingTest, ConstantRateFootageIsNotVariable) {
  const kagami::FootageTiming video = kagami::probe_footage_timing(kTiny + "/footage.mp4", 1);
  EXPECT_EQ(video.decoded_count, 24);
  EXPECT_EQ(video.container_count, 24);
  EXPECT_NEAR(video.mean_fps, 30.0, 0.01);
  EXPECT_NEAR(video.nominal_fps, 30.0, 0.01);
  EXPECT_FALSE(video.variable_rate) << video.variable_reason;
  for (int i = 0; i < 24; ++i) EXPECT_NEAR(video.timestamps[i], i / 30.0, 0.002) << i;

  // Cut by stream copy at a non-key frame: an edit list hides the first 6 of the 24 images the
  // container holds. The 18 shown are still at a constant rate, the last ones' times included.
  const std::string cut = path("cut.mp4");
  std::string err;
  ASSERT_EQ(kagami_test::run_command("ffmpeg -nostdin -loglevel error -y -ss 0.2 -i '" + kTiny +
                                         "/footage.mp4' -c copy '" + cut + "'",
                                     path("ffmpeg.txt"), &err),
            0)
      << err;
  const kagami::FootageTiming edited = kagami::probe_footage_timing(cut, 1);
  EXPECT_EQ(edited.decoded_count, 18);
  EXPECT_EQ(edited.container_count, 24);
  EXPECT_FALSE(edited.variable_rate) << edited.variable_reason;
  for (int i = 0; i < 18; ++i) EXPECT_NEAR(edited.timestamps[i], i / 30.0, 0.002) << i;

  fs::create_directories(dir_ / "seq");
  for (int f = 1; f <= 4; ++f) {
    cv::imwrite(path("seq/" + std::to_string(f) + ".png"), pattern_image(f));
  }
  const kagami::FootageTiming sequence = kagami::probe_footage_timing(path("seq/%d.png"), 1);
  EXPECT_TRUE(sequence.image_sequence);
  EXPECT_EQ(sequence.decoded_count, 4);
  EXPECT_FALSE(sequence.variable_rate);
}

TEST(FootageTiming, ConformRateAndMap) {
  EXPECT_EQ(kagami::conform_rate(29.8), 30.0);
  EXPECT_EQ(kagami::conform_rate(23.976), 24.0);
  EXPECT_EQ(kagami::conform_rate(49.0), 50.0);
  EXPECT_EQ(kagami::conform_rate(27.0), 27.0);
  EXPECT_EQ(kagami::conform_rate(12.4), 12.0);
  EXPECT_EQ(kagami::conform_rate(0.2), 1.0);
  // Images at 0, 40, 50, 150 ms, frames every 50 ms: the nearest image, ties to the earlier.
  const std::vector<int> map = kagami::conform_map({0.0, 0.04, 0.05, 0.15}, 20.0);
  EXPECT_EQ(map, (std::vector<int>{0, 2, 2, 3}));
  EXPECT_EQ(kagami::conform_map({0.0, 0.05}, 40.0), (std::vector<int>{0, 0, 1}));
}

TEST_F(FootageTimingTest, ConformedCopyShowsTheNearestImage) {
  const std::string clip = write_vfr_clip();
  const kagami::FootageTiming t = kagami::probe_footage_timing(clip, 1);
  const std::string folder = kagami::conform_folder_for(clip, 30.0);
  EXPECT_EQ(folder, path("vfr_kagami_30fps"));
  kagami::ConformOptions options;
  options.first_number = 1;
  const kagami::ConformedFootage copy = kagami::conform_footage(clip, t, folder, options);
  EXPECT_EQ(copy.rate, 30.0);
  EXPECT_EQ(copy.pattern, folder + "/frame_%05d.jpg");
  const std::vector<int> ticks = kept_ticks();
  // Frame n at n / 30 s = source frame 2n: the kept source frame nearest it, ties the earlier.
  const int frames = ticks.back() / 2 + 1;
  ASSERT_EQ(copy.frames, frames);
  int repeats = 0, skipped = int(ticks.size());
  for (int n = 0; n < frames; ++n) {
    int best = 0;
    for (size_t i = 1; i < ticks.size(); ++i) {
      if (std::abs(ticks[i] - 2 * n) < std::abs(ticks[best] - 2 * n)) best = int(i);
    }
    EXPECT_EQ(copy.source_images[n], best) << "frame " << n;
    const cv::Mat image = cv::imread(kagami::sequence_file(copy.pattern, 1 + n));
    ASSERT_FALSE(image.empty()) << "frame " << n;
    EXPECT_EQ(read_pattern(image), ticks[best]) << "frame " << n << " shows another image";
    if (n > 0 && copy.source_images[n] == copy.source_images[n - 1]) ++repeats;
  }
  skipped -= frames - repeats;
  EXPECT_GT(repeats, 0);  // the clip's 66.7 ms steps repeat an image
  EXPECT_GT(skipped, 0);  // and its 16.7 ms steps skip one
  EXPECT_FALSE(fs::exists(kagami::sequence_file(copy.pattern, 1 + frames)));
  const nlohmann::json record = kagami::read_json_file(folder + "/conformed.json");
  EXPECT_EQ(record["rate"], 30.0);
  EXPECT_EQ(record["frames"], frames);
  EXPECT_EQ(record["method"], "nearest_timestamp");
  EXPECT_EQ(record["source"], clip);

  // The copy read as footage: the images the solver decodes are the copy's.
  const kagami::FootageTiming again = kagami::probe_footage_timing(copy.pattern, 1);
  EXPECT_TRUE(again.image_sequence);
  EXPECT_EQ(again.decoded_count, frames);
}

TEST_F(FootageTimingTest, CancelledCopyLeavesNothingAndKeepsTheEarlierOne) {
  const std::string clip = write_vfr_clip();
  const kagami::FootageTiming t = kagami::probe_footage_timing(clip, 1);
  const std::string folder = path("copy");
  std::atomic<bool> cancel{false};
  auto cancel_at_half = [&](double f) {
    if (f >= 0.5) cancel = true;
  };
  EXPECT_THROW(kagami::conform_footage(clip, t, folder, {}, &cancel, cancel_at_half),
               kagami::Cancelled);
  EXPECT_FALSE(fs::exists(folder));
  for (const auto& entry : fs::directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().filename().string().find("copy"), std::string::npos)
        << "left behind: " << entry.path();
  }
  kagami::ConformOptions png;
  png.image_format = "png";
  const kagami::ConformedFootage first = kagami::conform_footage(clip, t, folder, png);
  cancel = false;
  EXPECT_THROW(kagami::conform_footage(clip, t, folder, {}, &cancel, cancel_at_half),
               kagami::Cancelled);
  EXPECT_TRUE(fs::exists(kagami::sequence_file(first.pattern, first.frames)));
  EXPECT_FALSE(fs::exists(folder + "/frame_00001.jpg"));
}

TEST_F(FootageTimingTest, ShotWhoseFrameCountDisagreesIsRefused) {
  const std::string clip = write_vfr_clip();
  nlohmann::json shot = kagami::read_json_file(kTiny + "/shot.json");
  shot["footage"] = clip;
  shot["camera"]["width"] = 160;
  shot["camera"]["height"] = 120;
  shot["frames"] = {1, 24};
  shot["footage_frames"] = 118;  // what Blender's movie clip shows for this video
  shot["footage_source"] = "elsewhere.mov";
  shot["conformed"] = {{"rate", 30}, {"frames", 60}, {"method", "nearest_timestamp"}};
  const std::string shot_path = path("shot.json");
  std::ofstream(shot_path) << shot.dump();
  const kagami::Shot loaded = kagami::load_shot(shot_path);
  EXPECT_EQ(loaded.footage_frames, 118);
  EXPECT_EQ(loaded.footage_source, path("elsewhere.mov"));
  EXPECT_EQ(kagami::shot_to_json(loaded)["conformed"]["rate"], 30);
  try {
    kagami::solve_motion(loaded, kagami::resolve_settings(loaded, ""), {});
    FAIL() << "a shot made for 118 images solved footage of 60";
  } catch (const kagami::FootageError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(clip), std::string::npos) << what;
    EXPECT_NE(what.find("decodes to 60 images"), std::string::npos) << what;
    EXPECT_NE(what.find("made for 118"), std::string::npos) << what;
    EXPECT_NE(what.find("variable-rate"), std::string::npos) << what;
  }
  // kagami-solve: the same one line, non-zero exit.
  std::string err;
  const int status = kagami_test::run_command(std::string(KAGAMI_BUILD_DIR) + "/kagami-solve '" +
                                                  shot_path + "' -o '" + path("m.json") + "'",
                                              path("err.txt"), &err);
  EXPECT_NE(status, 0);
  EXPECT_NE(err.find("decodes to 60 images, but the shot's frame numbers were made for 118"),
            std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(path("m.json")));

  // A range past footage_frames is the shot's error; a malformed record is named.
  shot["footage_frames"] = 20;
  std::ofstream(shot_path) << shot.dump();
  try {
    kagami::load_shot(shot_path);
    FAIL();
  } catch (const kagami::ShotError& e) {
    EXPECT_NE(std::string(e.what()).find("runs past the footage's 20 images (footage_frames)"),
              std::string::npos)
        << e.what();
  }
  shot["footage_frames"] = 60;
  shot["conformed"] = {{"rate", -1}, {"frames", 60}, {"method", "x"}};
  std::ofstream(shot_path) << shot.dump();
  EXPECT_THROW(kagami::load_shot(shot_path), kagami::ShotError);
}

}  // namespace
