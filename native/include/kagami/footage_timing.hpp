// When footage's images are shown: a probe that decodes a video once (how many images it really
// holds, each one's timestamp, whether the rate is constant), and a constant-rate copy of
// variable-rate video as an image sequence, so that Blender and the solver number frames alike.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "kagami/footage.hpp"

namespace kagami {

// What decoding the footage from its first image to its last found.
struct FootageTiming {
  bool image_sequence = false;
  int width = 0, height = 0;
  int decoded_count = 0;    // images decoded, in decode order (a sequence: its files, no gaps)
  int container_count = 0;  // the container's frame count (a sequence: decoded_count)
  double nominal_fps = 0;   // the container's rate (0 for a sequence)
  double mean_fps = 0;      // (decoded_count - 1) / (last - first timestamp); 0 below 2 images
  // Seconds from the first image to image i (a video; empty for a sequence). The decoder hands
  // out the last few images of B-frame video without a time: those `untimed_tail` images are
  // spread evenly between the last timed one and the container's end, or by the median step
  // (a video without any times: all of them, at the container's rate).
  std::vector<double> timestamps;
  int untimed_tail = 0;
  double min_step = 0, max_step = 0, median_step = 0;  // seconds between neighbouring images
  bool variable_rate = false;
  std::string variable_reason;  // why, in words ("steps between images of 16.7-50.0 ms")
};

// A step between two images is irregular when it differs from the median step by more than
// this share of it plus one millisecond (containers round times to their time base).
constexpr double kStepTolerance = 0.2;

// Decodes the footage image by image (video: decode order, with each image's presentation time
// from the decoder) and says whether its rate is variable: irregular steps, or a mean rate off
// the container's by more than 2 % (its images would not fill the container's timeline at its
// rate: count x rate disagrees). A container frame count that disagrees with regular times alone
// (an edit list that drops the first images) is not variable rate; decoded_count is the truth.
// first_frame numbers an image sequence as probe_footage does. Checks `cancel` between images
// (throws Cancelled); `progress` (0-1) may be empty. FootageError when it cannot be read.
FootageTiming probe_footage_timing(const std::string& path, int first_frame,
                                   const std::atomic<bool>* cancel = nullptr,
                                   const std::function<void(double)>& progress = {});

// The rate a constant-rate copy gets: the standard rate (24, 25, 30, 50, 60) within 5 % of
// the mean rate, else the nearest whole rate (at least 1).
double conform_rate(double mean_fps);

// For each frame n of a constant-rate copy at `rate` (time n / rate after the first image, up
// to the last image's time), the index of the image whose timestamp is nearest; of two equally
// near (within a microsecond), the earlier. `timestamps` in seconds, increasing.
std::vector<int> conform_map(const std::vector<double>& timestamps, double rate);

struct ConformOptions {
  double rate = 0;                   // 0: conform_rate(mean rate)
  std::string image_format = "jpg";  // "jpg" (quality jpeg_quality) or "png" (lossless)
  int jpeg_quality = 95;
  int first_number = 1;  // file number of frame 0 (the scene frame showing the first image)
};

struct ConformedFootage {
  std::string folder;   // the copy's folder
  std::string pattern;  // folder + "/frame_%05d.<ext>"
  double rate = 0;
  int frames = 0;                  // images in the copy
  std::vector<int> source_images;  // per frame of the copy, the decoded image it shows
};

// The folder a constant-rate copy of `footage` at `rate` goes to: beside it,
// "<folder>/<name>_kagami_<rate>fps" (rate as "30" or "29.97").
std::string conform_folder_for(const std::string& footage, double rate);

// Writes a constant-rate copy of a video as an image sequence in `folder`: frame n (file number
// first_number + n) is the decoded image conform_map picks, and "conformed.json" says what was
// done (docs/formats.md). Written into a temporary folder beside `folder` and renamed over it
// when complete, so a cancel (Cancelled), an error or a crash leaves no partial copy and an
// earlier copy as it was. `timing` is the probe of the same file; FootageError when the video
// decodes differently now, or cannot be written.
ConformedFootage conform_footage(const std::string& path, const FootageTiming& timing,
                                 const std::string& folder, const ConformOptions& options,
                                 const std::atomic<bool>* cancel = nullptr,
                                 const std::function<void(double)>& progress = {});

// Checks that the footage decodes to `expected` images (the count a shot's frame numbers were
// made for); throws FootageError "WHERE: 'PATH' decodes to N images, but ..." when it does not.
void check_footage_image_count(const std::string& where, const std::string& path, int first_frame,
                               int expected, const std::atomic<bool>* cancel = nullptr,
                               const std::function<void(double)>& progress = {});

}  // namespace kagami
