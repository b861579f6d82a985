// Faulty footage, made at test time from the tiny sample: a zero-byte or truncated video, a frame
// that fails to decode mid-range, an image sequence with a gap, a folder or an unreadable file
// where footage should be, a frame of another size. Each gives one message naming the file and
// the frame, from the library and from kagami-solve (one stderr line, non-zero exit).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "kagami/footage.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTiny = std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny";

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

class FootageFaultTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = kagami_test::per_test_dir("kagami-test-fault-"); }
  void TearDown() override {
    fs::permissions(dir_, fs::perms::all, fs::perm_options::add);
    fs::remove_all(dir_);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // The tiny sample's 24 frames as frames/0001.png ... 0024.png; returns the pattern.
  std::string write_sequence() const {
    fs::create_directories(dir_ / "frames");
    cv::VideoCapture video(kTiny + "/footage.mp4");
    cv::Mat image;
    for (int f = 1; video.read(image); ++f) {
      char name[32];
      std::snprintf(name, sizeof name, "frames/%04d.png", f);
      cv::imwrite(path(name), image);
    }
    return path("frames/%04d.png");
  }

  // The tiny sample's video re-encoded as Motion JPEG (one JPEG per frame, so a frame can be
  // damaged alone), with frame `damaged` (1-based; 0: none) overwritten with zeros.
  std::string write_mjpeg(int damaged) const {
    const std::string out = path("mjpeg.avi");
    cv::VideoCapture video(kTiny + "/footage.mp4");
    cv::VideoWriter writer(out, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30, {320, 240});
    cv::Mat image;
    while (video.read(image)) writer.write(image);
    writer.release();
    if (damaged > 0) {
      std::string bytes = read_bytes(out);
      std::vector<size_t> starts;  // JPEG start-of-image markers, one per frame
      for (size_t i = 0; i + 2 < bytes.size(); ++i)
        if (bytes.compare(i, 3, "\xFF\xD8\xFF") == 0) starts.push_back(i);
      EXPECT_EQ(starts.size(), 24u);
      for (size_t i = starts[damaged - 1]; i + 10 < starts[damaged]; ++i) bytes[i] = 0;
      write_bytes(out, bytes);
    }
    return out;
  }

  // A copy of the tiny shot naming `footage`; returns its path.
  std::string write_shot(const std::string& footage) const {
    nlohmann::json shot = kagami::read_json_file(kTiny + "/shot.json");
    shot["footage"] = footage;
    const std::string p = path("shot.json");
    std::ofstream(p) << shot.dump(1);
    return p;
  }

  // The footage's fault as the library reports it: probing, then reading the shot's 24 frames.
  static std::string library_error(const std::string& footage) {
    try {
      kagami::probe_footage(footage, 1, "shot.json: footage");
      kagami::read_footage(footage, 1, 1, 24, 0);
    } catch (const kagami::FootageError& e) {
      return e.what();
    }
    return "";
  }

  // kagami-solve on a shot naming `footage` (optionally as another user): its one stderr line.
  std::string cli_error(const std::string& footage, const std::string& prefix = "") const {
    std::string err;
    const std::string motion = path("motion.json");
    const int status = kagami_test::run_command(
        prefix + std::string(KAGAMI_BUILD_DIR) + "/kagami-solve '" + write_shot(footage) +
            "' -o '" + motion + "' --quiet --set joint_iterations=0 --set max_iterations=0",
        path("stderr.txt"), &err);
    EXPECT_NE(status, 0) << err;
    EXPECT_NE(status, -1) << "kagami-solve did not exit normally: " << err;
    EXPECT_FALSE(fs::exists(motion));
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    return err;
  }

  // Both ways, the message holds every needle.
  void expect_fault(const std::string& footage, const std::vector<std::string>& needles) {
    const std::string lib = library_error(footage), cli = cli_error(footage);
    ASSERT_FALSE(lib.empty()) << "the faulty footage read: " << footage;
    for (const auto& n : needles) {
      EXPECT_NE(lib.find(n), std::string::npos) << "library: " << lib << "\nmissing: " << n;
      EXPECT_NE(cli.find(n), std::string::npos) << "kagami-solve: " << cli << "\nmissing: " << n;
    }
    std::cout << "[ message  ] " << cli;
  }

  fs::path dir_;
};

TEST_F(FootageFaultTest, ZeroByteVideo) {
  write_bytes(path("empty.mp4"), "");
  expect_fault(path("empty.mp4"), {path("empty.mp4"), "is empty (0 bytes)"});
}

TEST_F(FootageFaultTest, TruncatedVideo) {
  // The sample keeps its index at the end: cut in half, the file is no video at all.
  const std::string bytes = read_bytes(kTiny + "/footage.mp4");
  write_bytes(path("half.mp4"), bytes.substr(0, bytes.size() / 2));
  expect_fault(path("half.mp4"), {path("half.mp4"), "not a video OpenCV can read", "truncated"});
}

TEST_F(FootageFaultTest, TruncatedVideoWithItsIndexFirst) {
  // With the index first (ffmpeg -movflags +faststart) the cut video still says 24 frames and
  // decoding stops inside them.
  const std::string full = path("faststart.mp4");
  ASSERT_EQ(std::system(("ffmpeg -loglevel error -y -i '" + kTiny +
                         "/footage.mp4' -c copy -movflags +faststart '" + full + "'")
                            .c_str()),
            0);
  const std::string bytes = read_bytes(full);
  write_bytes(path("cut.mp4"), bytes.substr(0, bytes.size() / 2));
  expect_fault(path("cut.mp4"), {path("cut.mp4"), "cannot be decoded", "of 24", "truncated"});
}

TEST_F(FootageFaultTest, FrameThatFailsToDecodeMidRange) {
  ASSERT_EQ(library_error(write_mjpeg(0)), "");  // the undamaged re-encoding reads
  expect_fault(write_mjpeg(13), {path("mjpeg.avi"), "frame 13 cannot be decoded", "of 24"});
}

TEST_F(FootageFaultTest, ImageSequenceWithAGap) {
  const std::string pattern = write_sequence();
  fs::remove(dir_ / "frames/0010.png");
  const std::string file = path("frames/0010.png");
  try {
    kagami::read_footage(pattern, 1, 1, 24, 0);
    FAIL() << "a sequence with a gap read";
  } catch (const kagami::FootageError& e) {
    EXPECT_NE(std::string(e.what()).find("frame 10 ('" + file + "') does not exist"),
              std::string::npos)
        << e.what();
  }
  const std::string cli = cli_error(pattern);
  EXPECT_NE(cli.find("frame 10 ('" + file + "') does not exist"), std::string::npos) << cli;
  EXPECT_NE(cli.find("gap"), std::string::npos) << cli;
  std::cout << "[ message  ] " << cli;
}

TEST_F(FootageFaultTest, FolderWhereTheVideoShouldBe) {
  fs::create_directories(dir_ / "clip.mp4");
  expect_fault(path("clip.mp4"), {path("clip.mp4"), "is a folder, not a file"});
}

TEST_F(FootageFaultTest, FolderWhereAnImageShouldBe) {
  const std::string pattern = write_sequence();
  fs::remove(dir_ / "frames/0007.png");
  fs::create_directories(dir_ / "frames/0007.png");
  expect_fault(pattern, {"frame 7", path("frames/0007.png"), "is a folder, not a file"});
}

TEST_F(FootageFaultTest, UnreadableVideo) {
  fs::copy_file(kTiny + "/footage.mp4", path("locked.mp4"));
  fs::permissions(path("locked.mp4"), fs::perms::none);
  // Root reads any file: kagami-solve runs as nobody then (setpriv, util-linux), in a folder it
  // may write to.
  const bool root = ::geteuid() == 0;
  fs::permissions(dir_, fs::perms::all);
  const std::string prefix = root ? "setpriv --reuid=65534 --regid=65534 --clear-groups " : "";
  const std::string cli = cli_error(path("locked.mp4"), prefix);
  EXPECT_NE(cli.find(path("locked.mp4")), std::string::npos) << cli;
  EXPECT_NE(cli.find("cannot be read (Permission denied)"), std::string::npos) << cli;
  if (!root) {
    EXPECT_NE(library_error(path("locked.mp4")).find("cannot be read (Permission denied)"),
              std::string::npos);
  }
  std::cout << "[ message  ] " << cli;
}

TEST_F(FootageFaultTest, ImageThatIsNotAnImage) {
  const std::string pattern = write_sequence();
  write_bytes(path("frames/0012.png"), "not a PNG at all");
  expect_fault(pattern, {"frame 12", path("frames/0012.png"), "could not be decoded"});
}

TEST_F(FootageFaultTest, FrameSizeChangesMidSequence) {
  const std::string pattern = write_sequence();
  cv::imwrite(path("frames/0012.png"), cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 90, 90)));
  expect_fault(pattern, {"frame 12", path("frames/0012.png"), "is 160x120, the others 320x240"});
}

}  // namespace
