// Decoding the shot's footage (video or image sequence) to float grey pyramids.
#include "kagami/footage.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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

// BGR float 0-1, halved `level` times as cv::pyrDown does.
cv::Mat to_colour_float(const cv::Mat& image, int level) {
  cv::Mat bgr;
  if (image.channels() == 3) {
    bgr = image;
  } else if (image.channels() == 4) {
    cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  } else {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  }
  // Halved in the image's own depth first: an 8-bit pyrDown is much cheaper than a
  // float one, and its rounding (half a grey level) is far below what the masks tell apart.
  cv::Mat small = bgr;
  for (int l = 0; l < level; ++l) {
    cv::Mat down;
    cv::pyrDown(small, down);
    small = down;
  }
  cv::Mat out;
  small.convertTo(out, CV_32FC3, unit_scale(small));
  return out;
}

cv::Mat to_grey_float(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    grey = image;
  }
  cv::Mat out;
  grey.convertTo(out, CV_32F, unit_scale(grey));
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

Footage read_footage(const std::string& path, int first_frame, int frame_begin, int frame_end,
                     int max_level, const std::atomic<bool>* cancel,
                     const std::function<void(double)>& progress, int colour_level) {
  Footage footage;
  footage.frame_begin = frame_begin;
  footage.frame_end = frame_end;
  const int count = frame_end - frame_begin + 1;
  if (count < 1) throw FootageError(path + ": empty frame range");
  footage.levels.assign(max_level + 1, std::vector<cv::Mat>(count));
  footage.colour_level = colour_level;
  if (colour_level >= 0) footage.colour.assign(count, cv::Mat());

  // `file`: the sequence's image for the frame, named in messages ("" for a video).
  auto store = [&](int index, const cv::Mat& image, const std::string& file) {
    const std::string frame =
        "frame " + std::to_string(frame_begin + index) + (file.empty() ? "" : " ('" + file + "')");
    if (image.empty()) throw FootageError(path + ": " + frame + " could not be decoded");
    cv::Mat grey = to_grey_float(image);
    if (index == 0) {
      footage.width = grey.cols;
      footage.height = grey.rows;
    } else if (grey.cols != footage.width || grey.rows != footage.height) {
      throw FootageError(path + ": " + frame + " is " + std::to_string(grey.cols) + "x" +
                         std::to_string(grey.rows) + ", the others " +
                         std::to_string(footage.width) + "x" + std::to_string(footage.height));
    }
    footage.levels[0][index] = grey;
    for (int l = 1; l <= max_level; ++l) {
      cv::pyrDown(footage.levels[l - 1][index], footage.levels[l][index]);
    }
    if (colour_level >= 0) footage.colour[index] = to_colour_float(image, colour_level);
    if (progress) progress(double(index + 1) / count);
  };
  auto check_cancel = [&] {
    if (cancel && cancel->load()) throw Cancelled();
  };

  if (is_image_sequence(path)) {
    const int start = sequence_start(path, first_frame);
    if (start < 0) throw FootageError(path + ": no image of the sequence exists");
    for (int i = 0; i < count; ++i) {
      check_cancel();
      const std::string file = sequence_file(path, start + (frame_begin + i - first_frame));
      const std::string problem = footage_file_problem(file);
      if (!problem.empty()) {
        throw FootageError(path + ": frame " + std::to_string(frame_begin + i) + " ('" + file +
                           "') " + problem);
      }
      store(i, cv::imread(file, cv::IMREAD_UNCHANGED), file);
    }
    return footage;
  }

  cv::VideoCapture capture = open_video(path);
  if (!capture.isOpened()) throw FootageError(path + ": not a video OpenCV can read");
  const int promised = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_COUNT));
  auto unreadable = [&](int images_read) {
    return video_read_error(path, first_frame, images_read, promised);
  };
  int index = 0;  // footage image index of the next decoded image
  cv::Mat image;
  const int skip = frame_begin - first_frame;
  while (index < skip) {
    check_cancel();
    if (!capture.grab()) throw unreadable(index);
    ++index;
  }
  for (int i = 0; i < count; ++i) {
    check_cancel();
    if (!capture.read(image)) throw unreadable(skip + i);
    store(i, image, "");
  }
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
