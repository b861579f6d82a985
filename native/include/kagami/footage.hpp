// Footage access for the solver: video files and image sequences through OpenCV, decoded to
// float grey (0-1), with a Gaussian image pyramid for coarse-to-fine photometric fitting.
#pragma once

#include <atomic>
#include <functional>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace kagami {

struct FootageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Raised when a cancellation flag stops a long operation; nothing is left half-done.
struct Cancelled : std::runtime_error {
  Cancelled() : std::runtime_error("cancelled") {}
};

// What the footage holds, found without decoding every image.
struct FootageInfo {
  bool image_sequence = false;
  int width = 0, height = 0;
  int image_count = 0;  // images from the footage's first image (video: the container's count)
};

// True when `path` is an image-sequence pattern: one printf-style "%d" / "%04d" or a run of '#'.
bool is_image_sequence(const std::string& path);
// The file of image number `number` of a sequence pattern.
std::string sequence_file(const std::string& pattern, int number);

// Opens the footage and reports its size and length. `where` prefixes messages ("shot.json:
// footage"). Throws FootageError when it is missing or unreadable. An image sequence's image 0 is
// the file numbered `first_frame` when it exists (Blender writes frame 1 as 0001.png), else the
// lowest-numbered of 0..9; images follow without gaps.
FootageInfo probe_footage(const std::string& path, int first_frame, const std::string& where);

// Decoded footage frames [frame_begin, frame_end] (shot frame numbers), grey float 0-1, and
// their pyramids: levels[l][i] is frame frame_begin + i halved l times.
struct Footage {
  int frame_begin = 0, frame_end = -1;
  int width = 0, height = 0;
  std::vector<std::vector<cv::Mat>> levels;  // [pyramid level][frame index], CV_32F
  int colour_level = -1;                     // pyramid level of `colour` (-1: none kept)
  std::vector<cv::Mat> colour;               // [frame index] CV_32FC3 BGR 0-1 at colour_level
  int frame_count() const { return frame_end - frame_begin + 1; }
  const cv::Mat& image(int level, int frame) const { return levels[level][frame - frame_begin]; }
};

// Reads the shot frames [frame_begin, frame_end]; footage image 0 is shot frame `first_frame`.
// Builds pyramid levels 0..max_level (each pyrDown of the one above). Checks `cancel` between
// images (throws Cancelled); `progress` (0-1) may be empty. colour_level >= 0 also keeps every
// image in colour at that pyramid level (grey footage: its grey in all three channels).
Footage read_footage(const std::string& path, int first_frame, int frame_begin, int frame_end,
                     int max_level, const std::atomic<bool>* cancel = nullptr,
                     const std::function<void(double)>& progress = {}, int colour_level = -1);

// The image files of the shot frames [frame_begin, frame_end] of an image-sequence pattern
// (footage image 0 is shot frame first_frame); FootageError when one does not exist.
std::vector<std::string> sequence_files(const std::string& pattern, int first_frame,
                                        int frame_begin, int frame_end);

// Decodes the shot frames [frame_begin, frame_end] one at a time, in order, and hands each to
// `each(frame, image)` as decoded (8-bit BGR for most footage), keeping none: for passes that
// need full-size colour but not the whole range at once. Checks `cancel` between images.
void for_each_footage_image(const std::string& path, int first_frame, int frame_begin,
                            int frame_end, const std::atomic<bool>* cancel,
                            const std::function<void(int, const cv::Mat&)>& each);

}  // namespace kagami
