// Footage access for the solver: video files and image sequences through OpenCV, decoded to
// float grey (0-1), with a Gaussian image pyramid for coarse-to-fine photometric fitting, kept
// compactly in memory or decoded again for each pass over a long or large shot.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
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

// One decoded footage image as the solver keeps it: its grey in the footage's own depth (CV_8U
// for 8-bit footage, CV_16U or CV_32F for deeper), full size, and (when colour is kept) its BGR
// in the same depth, halved colour_level times as cv::pyrDown does.
struct FootageImage {
  cv::Mat grey, colour;
  size_t bytes() const {
    return grey.total() * grey.elemSize() + colour.total() * colour.elemSize();
  }
};

// The shot frames [frame_begin, frame_end] of the footage: grey float 0-1 at pyramid levels
// 0..max_level (each a cv::pyrDown of the one above) and, with colour_level >= 0, BGR float 0-1 at
// that level and coarser. The images are kept (`kept`, in the footage's own depth: a quarter of
// float grey for 8-bit footage) when they fit read_footage's keep_bytes; else every pass decodes
// the footage again, so that a long or large shot holds one image at a time. Either way a pass
// sees the same values: the float images are made from the decoded ones by the same steps.
struct Footage {
  std::string path;  // empty: the images are the kept ones alone (made in memory)
  int first_frame = 1;
  int frame_begin = 0, frame_end = -1;
  int width = 0, height = 0;
  int max_level = 0;
  int colour_level = -1;                      // pyramid level of the colour images (-1: none)
  std::vector<FootageImage> kept;             // [frame index], or empty when decoded per pass
  const std::atomic<bool>* cancel = nullptr;  // checked between the images of a pass

  int frame_count() const { return frame_end - frame_begin + 1; }
  // Bytes the kept images take (0 when decoded per pass).
  size_t kept_bytes() const;
  // Hands the shot frames `frames` (ascending, in [frame_begin, frame_end]) to `each(frame,
  // image)` in order: the kept images, or decoded one at a time (a video is read from its start,
  // the frames between skipped). Throws FootageError, or Cancelled when `cancel` is set.
  void each(const std::vector<int>& frames,
            const std::function<void(int, const FootageImage&)>& each) const;
  // ... every frame of the range.
  void each(const std::function<void(int, const FootageImage&)>& each) const;
  // The grey float 0-1 (CV_32F) of a decoded image at pyramid level `level` (0..max_level).
  static cv::Mat grey_at(const FootageImage& image, int level);
  // Its colour float 0-1 (CV_32FC3 BGR) at pyramid level `level` >= colour_level.
  cv::Mat colour_at(const FootageImage& image, int level) const;
  // One frame's grey / colour at a level: for tests and tools (a pass over the range uses each(),
  // as this decodes the frame on its own when the images are not kept).
  cv::Mat image(int level, int frame) const;
  cv::Mat colour_image(int level, int frame) const;
  // The size of pyramid level `level` (cv::pyrDown rounds up).
  cv::Size level_size(int level) const;
};

struct FootageCursor;

// A pass over the footage in several calls, frames ascending: a video stays open at the image
// reached (Footage::each opens it afresh each time).
class FootageReader {
 public:
  explicit FootageReader(const Footage& footage);
  ~FootageReader();
  FootageReader(const FootageReader&) = delete;
  FootageReader& operator=(const FootageReader&) = delete;
  void each(const std::vector<int>& frames,
            const std::function<void(int, const FootageImage&)>& each);

 private:
  const Footage& footage_;
  std::unique_ptr<FootageCursor> cursor_;
};

// What read_footage keeps in memory at most (bytes): above it, passes decode the footage again.
constexpr size_t kFootageKeepBytes = size_t(256) << 20;

// Reads the shot frames [frame_begin, frame_end] once (checking every image decodes, and has one
// size); footage image 0 is shot frame `first_frame`. Pyramid levels 0..max_level are given by
// the footage's grey_at. Checks `cancel` between images (throws Cancelled), here and in every
// later pass; `progress` (0-1) may be empty. colour_level >= 0 also keeps every image in colour at
// that pyramid level (grey footage: its grey in all three channels). The images are kept when
// they take at most `keep_bytes`.
Footage read_footage(const std::string& path, int first_frame, int frame_begin, int frame_end,
                     int max_level, const std::atomic<bool>* cancel = nullptr,
                     const std::function<void(double)>& progress = {}, int colour_level = -1,
                     size_t keep_bytes = kFootageKeepBytes);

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
