// Decoding the shot's footage (video or image sequence) to float grey pyramids.
#include "kagami/footage.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <regex>

#include "footage_files.hpp"

namespace kagami {

namespace {

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// "%d", "%04d" or a run of '#': the position and length of the number field in a pattern.
bool find_number_field(const std::string& path, size_t* pos, size_t* len, int* width) {
  // At most two digits of width: "%0999999999d" is no pattern a sequence is written with.
  static const std::regex printf_field("%0?([0-9]{0,2})d");
  std::smatch m;
  if (std::regex_search(path, m, printf_field)) {
    *pos = static_cast<size_t>(m.position(0));
    *len = static_cast<size_t>(m.length(0));
    *width = m[1].length() ? std::stoi(m[1].str()) : 0;
    return true;
  }
  const size_t hash = path.find('#');
  if (hash != std::string::npos) {
    size_t end = hash;
    while (end < path.size() && path[end] == '#') ++end;
    *pos = hash;
    *len = end - hash;
    *width = static_cast<int>(end - hash);
    return true;
  }
  return false;
}

// What maps an image's integer depth to 0-1 (float images are taken as they are).
double unit_scale(const cv::Mat& image) {
  return image.depth() == CV_16U ? 1.0 / 65535.0 : image.depth() == CV_8U ? 1.0 / 255.0 : 1.0;
}

// BGR in the image's own depth, halved `level` times as cv::pyrDown does. Halved in that depth:
// an 8-bit pyrDown is much cheaper than a float one, and its rounding (half a grey level) is far
// below what the masks tell apart.
cv::Mat to_colour(const cv::Mat& image, int level) {
  cv::Mat bgr;
  if (image.channels() == 3) {
    bgr = image;
  } else if (image.channels() == 4) {
    cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  } else {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  }
  cv::Mat small = bgr;
  for (int l = 0; l < level; ++l) {
    cv::Mat down;
    cv::pyrDown(small, down);
    small = down;
  }
  // Its own pixels: a video's decoded image is overwritten by the next.
  return small.data == image.data ? small.clone() : small;
}

// Grey in the image's own depth.
cv::Mat to_grey(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    grey = image.clone();
  }
  return grey;
}

FootageImage footage_image(const cv::Mat& decoded, int colour_level) {
  FootageImage out;
  out.grey = to_grey(decoded);
  if (colour_level >= 0) out.colour = to_colour(decoded, colour_level);
  return out;
}

// Why the video's next image (after `images_read`) did not come: a read failing before the
// container's image count (`promised`) is a damaged frame, after it the end of the video.
FootageError video_read_error(const std::string& path, int first_frame, int images_read,
                              int promised) {
  const int frame = first_frame + images_read;
  if (images_read < promised) {
    return FootageError(path + ": frame " + std::to_string(frame) + " cannot be decoded (image " +
                        std::to_string(images_read + 1) + " of " + std::to_string(promised) +
                        " the video holds: damaged or truncated)");
  }
  return FootageError(path + ": the video ends after " + std::to_string(images_read) +
                      " images, before frame " + std::to_string(frame));
}

}  // namespace

// Where a pass over the footage is: a video stays open at the image reached, so that passes
// asking for frame after frame (a stretch at a time) decode each once. Frames before the one
// reached reopen the video.
struct FootageCursor {
  std::string path;
  int first_frame = 1;
  bool sequence = false;
  int start = -1;  // the sequence's image 0 number
  cv::VideoCapture capture;
  int promised = 0;
  int index = 0;  // footage image index of the video's next decoded image
  cv::Mat image;

  FootageCursor(const std::string& p, int first) : path(p), first_frame(first) {
    sequence = is_image_sequence(path);
    if (sequence) {
      start = sequence_start(path, first_frame);
      if (start < 0) throw FootageError(path + ": no image of the sequence exists");
    } else {
      open();
    }
  }

  void open() {
    capture = open_video(path);
    if (!capture.isOpened()) throw FootageError(path + ": not a video OpenCV can read");
    promised = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_COUNT));
    index = 0;
  }

  // Decodes the shot frames `frames` (ascending) and hands each to `each(frame, image, file)`,
  // `file` the sequence's image named in messages ("" for a video). The video's images before and
  // between the asked ones are grabbed without conversion.
  void read(const std::vector<int>& frames, const std::atomic<bool>* cancel,
            const std::function<void(int, const cv::Mat&, const std::string&)>& each) {
    auto check_cancel = [&] {
      if (cancel && cancel->load()) throw Cancelled();
    };
    for (int frame : frames) {
      check_cancel();
      if (sequence) {
        const std::string file = sequence_file(path, start + (frame - first_frame));
        const std::string problem = footage_file_problem(file);
        if (!problem.empty()) {
          throw FootageError(path + ": frame " + std::to_string(frame) + " ('" + file + "') " +
                             problem);
        }
        each(frame, cv::imread(file, cv::IMREAD_UNCHANGED), file);
        continue;
      }
      const int wanted = frame - first_frame;
      if (wanted < index) open();
      while (index < wanted) {
        check_cancel();
        if (!capture.grab()) throw video_read_error(path, first_frame, index, promised);
        ++index;
      }
      if (!capture.read(image)) throw video_read_error(path, first_frame, index, promised);
      ++index;
      each(frame, image, "");
    }
  }
};

namespace {

// The frames [begin, end].
std::vector<int> frame_range(int begin, int end) {
  std::vector<int> frames;
  for (int f = begin; f <= end; ++f) frames.push_back(f);
  return frames;
}

}  // namespace

std::string footage_file_problem(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return "does not exist";
  if (S_ISDIR(st.st_mode)) return "is a folder, not a file";
  if (!S_ISREG(st.st_mode)) return "is not a regular file";
  if (::access(path.c_str(), R_OK) != 0)
    return "cannot be read (" + std::string(std::strerror(errno)) + ")";
  if (st.st_size == 0) return "is empty (0 bytes)";
  return "";
}

// Video backends print their own diagnostics (FFmpeg's "moov atom not found", GStreamer
// warnings) on stderr; the solver reports one clear line instead. The user's own setting of
// OPENCV_FFMPEG_LOGLEVEL wins.
cv::VideoCapture open_video(const std::string& path) {
  static const bool quiet = [] {
    ::setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", 0);
    return true;
  }();
  (void)quiet;
  cv::VideoCapture capture;
  capture.open(path, cv::CAP_FFMPEG);
  return capture;
}

// Number of the sequence's image 0: the file numbered first_frame when it exists (Blender
// writes frame 1 as 0001.png), else the lowest of 0..9 that exists; -1 when there is none.
int sequence_start(const std::string& pattern, int first_frame) {
  if (file_exists(sequence_file(pattern, first_frame))) return first_frame;
  for (int n = 0; n < 10; ++n) {
    if (file_exists(sequence_file(pattern, n))) return n;
  }
  return -1;
}

bool is_image_sequence(const std::string& path) {
  size_t pos, len;
  int width;
  return find_number_field(path, &pos, &len, &width);
}

std::string sequence_frame_file(const std::string& pattern, int first_frame, int frame) {
  const int start = sequence_start(pattern, first_frame);
  return start < 0 ? "" : sequence_file(pattern, start + frame - first_frame);
}

std::string sequence_file(const std::string& pattern, int number) {
  size_t pos, len;
  int width;
  if (!find_number_field(pattern, &pos, &len, &width)) return pattern;
  std::string digits = std::to_string(number);
  if (static_cast<int>(digits.size()) < width) digits.insert(0, width - digits.size(), '0');
  return pattern.substr(0, pos) + digits + pattern.substr(pos + len);
}

FootageInfo probe_footage(const std::string& path, int first_frame, const std::string& where) {
  FootageInfo info;
  if (is_image_sequence(path)) {
    info.image_sequence = true;
    const int start = sequence_start(path, first_frame);
    if (start < 0) {
      throw FootageError(where + ": no image of the sequence '" + path + "' exists (tried " +
                         sequence_file(path, 0) + " .. " + sequence_file(path, 9) + ")");
    }
    const std::string first_file = sequence_file(path, start);
    const std::string problem = footage_file_problem(first_file);
    if (!problem.empty()) throw FootageError(where + ": '" + first_file + "' " + problem);
    const cv::Mat first = cv::imread(first_file, cv::IMREAD_UNCHANGED);
    if (first.empty()) {
      throw FootageError(where + ": '" + first_file + "' is not a readable image");
    }
    info.width = first.cols;
    info.height = first.rows;
    int n = start;
    while (file_exists(sequence_file(path, n))) ++n;
    info.image_count = n - start;
    return info;
  }
  const std::string problem = footage_file_problem(path);
  if (!problem.empty()) throw FootageError(where + ": '" + path + "' " + problem);
  cv::VideoCapture capture = open_video(path);
  if (!capture.isOpened()) {
    throw FootageError(where + ": '" + path +
                       "' is not a video OpenCV can read (damaged, truncated or not a video)");
  }
  info.width = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_WIDTH));
  info.height = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_HEIGHT));
  info.image_count = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_COUNT));
  if (info.width <= 0 || info.height <= 0) {
    throw FootageError(where + ": '" + path + "' has no readable video stream");
  }
  return info;
}

size_t Footage::kept_bytes() const {
  size_t n = 0;
  for (const FootageImage& image : kept) n += image.bytes();
  return n;
}

cv::Size Footage::level_size(int level) const {
  cv::Size size(width, height);
  for (int l = 0; l < level; ++l) size = cv::Size((size.width + 1) / 2, (size.height + 1) / 2);
  return size;
}

FootageReader::FootageReader(const Footage& footage) : footage_(footage) {}
FootageReader::~FootageReader() = default;

void FootageReader::each(const std::vector<int>& frames,
                         const std::function<void(int, const FootageImage&)>& fn) {
  const Footage& f = footage_;
  for (int frame : frames) {
    if (frame < f.frame_begin || frame > f.frame_end)
      throw std::logic_error("footage: frame " + std::to_string(frame) + " is outside the range");
  }
  if (!f.kept.empty() || f.path.empty()) {
    for (int frame : frames) {
      if (f.cancel && f.cancel->load()) throw Cancelled();
      fn(frame, f.kept.at(frame - f.frame_begin));
    }
    return;
  }
  if (!cursor_) cursor_ = std::make_unique<FootageCursor>(f.path, f.first_frame);
  cursor_->read(frames, f.cancel, [&](int frame, const cv::Mat& decoded, const std::string& file) {
    const std::string what =
        "frame " + std::to_string(frame) + (file.empty() ? "" : " ('" + file + "')");
    if (decoded.empty()) throw FootageError(f.path + ": " + what + " could not be decoded");
    if (decoded.cols != f.width || decoded.rows != f.height) {
      throw FootageError(f.path + ": " + what + " is now " + std::to_string(decoded.cols) + "x" +
                         std::to_string(decoded.rows) + ", first read as " +
                         std::to_string(f.width) + "x" + std::to_string(f.height));
    }
    fn(frame, footage_image(decoded, f.colour_level));
  });
}

void Footage::each(const std::vector<int>& frames,
                   const std::function<void(int, const FootageImage&)>& fn) const {
  FootageReader(*this).each(frames, fn);
}

void Footage::each(const std::function<void(int, const FootageImage&)>& fn) const {
  each(frame_range(frame_begin, frame_end), fn);
}

cv::Mat Footage::grey_at(const FootageImage& image, int level) {
  cv::Mat out;
  image.grey.convertTo(out, CV_32F, unit_scale(image.grey));
  for (int l = 0; l < level; ++l) {
    cv::Mat down;
    cv::pyrDown(out, down);
    out = down;
  }
  return out;
}

cv::Mat Footage::colour_at(const FootageImage& image, int level) const {
  if (colour_level < 0 || level < colour_level)
    throw std::logic_error("footage: no colour kept at pyramid level " + std::to_string(level));
  cv::Mat out;
  image.colour.convertTo(out, CV_32FC3, unit_scale(image.colour));
  for (int l = colour_level; l < level; ++l) {
    cv::Mat down;
    cv::pyrDown(out, down);
    out = down;
  }
  return out;
}

cv::Mat Footage::image(int level, int frame) const {
  cv::Mat out;
  each({frame}, [&](int, const FootageImage& im) { out = grey_at(im, level); });
  return out;
}

cv::Mat Footage::colour_image(int level, int frame) const {
  cv::Mat out;
  each({frame}, [&](int, const FootageImage& im) { out = colour_at(im, level); });
  return out;
}

Footage read_footage(const std::string& path, int first_frame, int frame_begin, int frame_end,
                     int max_level, const std::atomic<bool>* cancel,
                     const std::function<void(double)>& progress, int colour_level,
                     size_t keep_bytes) {
  Footage footage;
  footage.path = path;
  footage.first_frame = first_frame;
  footage.frame_begin = frame_begin;
  footage.frame_end = frame_end;
  footage.max_level = max_level;
  footage.colour_level = colour_level;
  footage.cancel = cancel;
  const int count = frame_end - frame_begin + 1;
  if (count < 1) throw FootageError(path + ": empty frame range");
  bool keep = false;
  FootageCursor(path, first_frame)
      .read(frame_range(frame_begin, frame_end), cancel,
            [&](int f, const cv::Mat& decoded, const std::string& file) {
              const int index = f - frame_begin;
              const std::string frame =
                  "frame " + std::to_string(f) + (file.empty() ? "" : " ('" + file + "')");
              if (decoded.empty())
                throw FootageError(path + ": " + frame + " could not be decoded");
              if (index == 0) {
                footage.width = decoded.cols;
                footage.height = decoded.rows;
              } else if (decoded.cols != footage.width || decoded.rows != footage.height) {
                throw FootageError(path + ": " + frame + " is " + std::to_string(decoded.cols) +
                                   "x" + std::to_string(decoded.rows) + ", the others " +
                                   std::to_string(footage.width) + "x" +
                                   std::to_string(footage.height));
              }
              if (index == 0 || keep) {
                FootageImage image = footage_image(decoded, colour_level);
                if (index == 0) keep = image.bytes() * size_t(count) <= keep_bytes;
                if (keep) footage.kept.push_back(std::move(image));
              }
              if (progress) progress(double(index + 1) / count);
            });
  return footage;
}

std::vector<std::string> sequence_files(const std::string& pattern, int first_frame,
                                        int frame_begin, int frame_end) {
  const int start = sequence_start(pattern, first_frame);
  if (start < 0) throw FootageError(pattern + ": no image of the sequence exists");
  std::vector<std::string> files;
  for (int frame = frame_begin; frame <= frame_end; ++frame) {
    files.push_back(sequence_file(pattern, start + (frame - first_frame)));
    if (!file_exists(files.back())) {
      throw FootageError(pattern + ": frame " + std::to_string(frame) + " ('" + files.back() +
                         "') does not exist");
    }
  }
  return files;
}

void for_each_footage_image(const std::string& path, int first_frame, int frame_begin,
                            int frame_end, const std::atomic<bool>* cancel,
                            const std::function<void(int, const cv::Mat&)>& each) {
  auto check_cancel = [&] {
    if (cancel && cancel->load()) throw Cancelled();
  };
  auto hand_over = [&](int frame, const cv::Mat& image) {
    if (image.empty()) {
      throw FootageError(path + ": frame " + std::to_string(frame) + " could not be decoded");
    }
    each(frame, image);
  };
  if (is_image_sequence(path)) {
    const std::vector<std::string> files =
        sequence_files(path, first_frame, frame_begin, frame_end);
    for (int frame = frame_begin; frame <= frame_end; ++frame) {
      check_cancel();
      hand_over(frame, cv::imread(files[frame - frame_begin], cv::IMREAD_UNCHANGED));
    }
    return;
  }
  cv::VideoCapture capture = open_video(path);
  if (!capture.isOpened()) throw FootageError(path + ": not a video OpenCV can read");
  for (int index = 0; index < frame_begin - first_frame; ++index) {
    check_cancel();
    if (!capture.grab()) {
      throw FootageError(path + ": the video ends after " + std::to_string(index) +
                         " images, before frame " + std::to_string(frame_begin));
    }
  }
  cv::Mat image;
  for (int frame = frame_begin; frame <= frame_end; ++frame) {
    check_cancel();
    if (!capture.read(image)) {
      throw FootageError(path + ": the video ends after " + std::to_string(frame - first_frame) +
                         " images, before frame " + std::to_string(frame));
    }
    hand_over(frame, image);
  }
}

}  // namespace kagami
