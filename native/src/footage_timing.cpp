// Footage timing (footage_timing.hpp): the probe that decodes a video once, and the constant-rate
// copy of variable-rate video written as an image sequence, complete or not at all.
#include "kagami/footage_timing.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "footage_files.hpp"

namespace kagami {

namespace fs = std::filesystem;

namespace {

void check_cancel(const std::atomic<bool>* cancel) {
  if (cancel && cancel->load()) throw Cancelled();
}

std::string ms(double seconds) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", 1000.0 * seconds);
  return text;
}

std::string rate_text(double fps) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", fps);
  return text;
}

double median(std::vector<double> values) {
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// The last images a decoder hands out when it is drained at the end carry no time (OpenCV
// reports 0). They are spread evenly up to the container's end (frame count / rate, the stream's
// duration) when the container counts the images decoded and that spacing is one of the steps
// already seen, else by the median step. Video without any times is taken as constant-rate at
// the container's rate.
void time_untimed_tail(FootageTiming& t, double container_end) {
  const int n = static_cast<int>(t.timestamps.size());
  int timed = n;
  while (timed > 1 && t.timestamps[timed - 1] <= t.timestamps[timed - 2]) --timed;
  if (timed == n) return;
  t.untimed_tail = n - timed;
  if (timed < 2) {
    const double rate = t.nominal_fps > 0 ? t.nominal_fps : 30.0;
    for (int i = 0; i < n; ++i) t.timestamps[i] = i / rate;
    t.untimed_tail = n;
    return;
  }
  std::vector<double> steps;
  for (int i = 1; i < timed; ++i) steps.push_back(t.timestamps[i] - t.timestamps[i - 1]);
  const double last = t.timestamps[timed - 1];
  const double shortest = *std::min_element(steps.begin(), steps.end());
  const double longest = *std::max_element(steps.begin(), steps.end());
  const double to_end = (container_end - last) / (t.untimed_tail + 1);
  const bool end_fits =
      t.container_count == n && to_end >= shortest - 1e-4 && to_end <= longest + 1e-4;
  const double step = end_fits ? to_end : median(steps);
  for (int i = timed; i < n; ++i) t.timestamps[i] = last + (i - timed + 1) * step;
}

// Steps, mean rate and whether the rate is variable, from the timestamps and counts.
void judge_rate(FootageTiming& t) {
  const int n = static_cast<int>(t.timestamps.size());
  if (n < 2) return;
  std::vector<double> steps;
  for (int i = 1; i < n; ++i) steps.push_back(t.timestamps[i] - t.timestamps[i - 1]);
  t.min_step = *std::min_element(steps.begin(), steps.end());
  t.max_step = *std::max_element(steps.begin(), steps.end());
  t.median_step = median(steps);
  const double span = t.timestamps.back() - t.timestamps.front();
  t.mean_fps = span > 0 ? (n - 1) / span : 0;
  std::vector<std::string> reasons;
  if (t.median_step <= 0 || t.min_step <= 0) {
    reasons.push_back("its images' times do not increase");
  } else {
    const double allowed = kStepTolerance * t.median_step + 0.001;
    if (t.max_step - t.median_step > allowed || t.median_step - t.min_step > allowed) {
      reasons.push_back("steps between images of " + ms(t.min_step) + "-" + ms(t.max_step) + " ms");
    }
  }
  if (t.nominal_fps > 0 && t.mean_fps > 0 && std::abs(t.mean_fps / t.nominal_fps - 1) > 0.02) {
    reasons.push_back(rate_text(t.mean_fps) + " fps on average, the container says " +
                      rate_text(t.nominal_fps));
  }
  t.variable_rate = !reasons.empty();
  for (size_t i = 0; i < reasons.size(); ++i) {
    t.variable_reason += (i ? "; " : "") + reasons[i];
  }
}

FootageTiming probe_sequence(const std::string& path, int first_frame) {
  const FootageInfo info = probe_footage(path, first_frame, "footage");
  FootageTiming t;
  t.image_sequence = true;
  t.width = info.width;
  t.height = info.height;
  t.decoded_count = t.container_count = info.image_count;
  return t;
}

std::string stat_identity(const std::string& path, long long* mtime_ns) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return "";
  *mtime_ns = static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
  return std::to_string(static_cast<long long>(st.st_size));
}

// Writes `bytes` to a new file; FootageError naming it when that fails.
void write_bytes(const std::string& file, const std::vector<uchar>& bytes) {
  std::FILE* f = std::fopen(file.c_str(), "wb");
  if (!f) throw FootageError(file + ": cannot be written (" + std::strerror(errno) + ")");
  const size_t written = std::fwrite(bytes.data(), 1, bytes.size(), f);
  const int close_error = std::fclose(f) == 0 ? 0 : errno;
  if (written != bytes.size() || close_error) {
    throw FootageError(file + ": writing failed (" +
                       std::strerror(close_error ? close_error : ENOSPC) + ")");
  }
}

// A folder filled under a temporary name beside the target and renamed over it by commit();
// removed when the owner goes out of scope without commit() (cancel, error).
class AtomicFolder {
 public:
  explicit AtomicFolder(const std::string& folder)
      : folder_(fs::path(folder).lexically_normal().string()),
        temporary_(folder_ + ".part-" + std::to_string(::getpid())) {
    std::error_code ec;
    fs::remove_all(temporary_, ec);
    fs::create_directories(temporary_, ec);
    if (ec) {
      throw FootageError(folder_ + ": cannot be made (" + ec.message() +
                         "): is the footage's folder writable?");
    }
  }
  AtomicFolder(const AtomicFolder&) = delete;
  AtomicFolder& operator=(const AtomicFolder&) = delete;
  ~AtomicFolder() {
    std::error_code ec;
    if (!committed_) fs::remove_all(temporary_, ec);
  }
  const std::string& temporary() const { return temporary_; }

  // Flushes the files to disk and puts the folder in place of any earlier one.
  void commit() {
    const int fd = ::open(temporary_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
      ::syncfs(fd);
      ::close(fd);
    }
    std::error_code ec;
    const std::string old = folder_ + ".old-" + std::to_string(::getpid());
    const bool had_old = fs::exists(folder_, ec);
    if (had_old) fs::rename(folder_, old, ec);
    if (!ec) fs::rename(temporary_, folder_, ec);
    if (ec) {
      const std::string why = ec.message();
      if (had_old && !fs::exists(folder_)) fs::rename(old, folder_, ec);
      throw FootageError(folder_ + ": cannot be put in place (" + why + ")");
    }
    committed_ = true;
    fs::remove_all(old, ec);
  }

 private:
  std::string folder_, temporary_;
  bool committed_ = false;
};

}  // namespace

FootageTiming probe_footage_timing(const std::string& path, int first_frame,
                                   const std::atomic<bool>* cancel,
                                   const std::function<void(double)>& progress) {
  if (is_image_sequence(path)) return probe_sequence(path, first_frame);
  const FootageInfo info = probe_footage(path, first_frame, "footage");
  cv::VideoCapture capture = open_video(path);
  if (!capture.isOpened()) throw FootageError(path + ": not a video OpenCV can read");
  FootageTiming t;
  t.width = info.width;
  t.height = info.height;
  t.container_count = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_COUNT));
  t.nominal_fps = capture.get(cv::CAP_PROP_FPS);
  while (true) {
    check_cancel(cancel);
    if (!capture.grab()) break;
    t.timestamps.push_back(capture.get(cv::CAP_PROP_POS_MSEC) / 1000.0);
    if (progress && t.container_count > 0) {
      progress(std::min(1.0, double(t.timestamps.size()) / t.container_count));
    }
  }
  t.decoded_count = static_cast<int>(t.timestamps.size());
  if (t.decoded_count == 0) throw FootageError(path + ": no image of the video can be decoded");
  const double first = t.timestamps.front();
  for (double& s : t.timestamps) s -= first;
  const double container_end =
      t.container_count > 0 && t.nominal_fps > 0 ? t.container_count / t.nominal_fps - first : 0;
  time_untimed_tail(t, container_end);
  judge_rate(t);
  if (progress) progress(1.0);
  return t;
}

double conform_rate(double mean_fps) {
  for (double standard : {24.0, 25.0, 30.0, 50.0, 60.0}) {
    if (std::abs(mean_fps / standard - 1) <= 0.05) return standard;
  }
  return std::max(1.0, std::round(mean_fps));
}

std::vector<int> conform_map(const std::vector<double>& timestamps, double rate) {
  std::vector<int> map;
  if (timestamps.empty() || !(rate > 0)) return map;
  const double first = timestamps.front(), last = timestamps.back();
  const int frames = static_cast<int>(std::floor((last - first) * rate + 0.5)) + 1;
  size_t i = 0;  // the image at or before the frame's time
  for (int n = 0; n < frames; ++n) {
    const double time = first + n / rate;
    while (i + 1 < timestamps.size() && timestamps[i + 1] <= time) ++i;
    size_t pick = i;
    if (i + 1 < timestamps.size() &&
        timestamps[i + 1] - time < std::abs(time - timestamps[i]) - 1e-6) {
      pick = i + 1;
    }
    map.push_back(static_cast<int>(pick));
  }
  return map;
}

std::string conform_folder_for(const std::string& footage, double rate) {
  const fs::path p = fs::absolute(footage).lexically_normal();
  return (p.parent_path() / (p.stem().string() + "_kagami_" + rate_text(rate) + "fps")).string();
}

ConformedFootage conform_footage(const std::string& path, const FootageTiming& timing,
                                 const std::string& folder, const ConformOptions& options,
                                 const std::atomic<bool>* cancel,
                                 const std::function<void(double)>& progress) {
  if (timing.image_sequence || timing.timestamps.empty()) {
    throw FootageError(path + ": only a video can be conformed to a constant rate");
  }
  const std::string ext = options.image_format;
  if (ext != "jpg" && ext != "png") {
    throw FootageError(path + ": conformed images are \"jpg\" or \"png\", not \"" + ext + "\"");
  }
  ConformedFootage out;
  out.rate = options.rate > 0 ? options.rate : conform_rate(timing.mean_fps);
  out.source_images = conform_map(timing.timestamps, out.rate);
  out.frames = static_cast<int>(out.source_images.size());
  out.folder = fs::path(folder).lexically_normal().string();
  out.pattern = out.folder + "/frame_%05d." + ext;

  // Frames showing each decoded image (none for images the rate skips, several when it repeats).
  std::vector<std::vector<int>> shown_in(timing.decoded_count);
  for (int n = 0; n < out.frames; ++n) shown_in[out.source_images[n]].push_back(n);
  const std::vector<int> params =
      ext == "jpg" ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality}
                   : std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 1};

  AtomicFolder staging(out.folder);
  cv::VideoCapture capture = open_video(path);
  if (!capture.isOpened()) throw FootageError(path + ": not a video OpenCV can read");
  cv::Mat image;
  std::vector<uchar> encoded;
  for (int i = 0; i < timing.decoded_count; ++i) {
    check_cancel(cancel);
    if (shown_in[i].empty() ? !capture.grab() : !capture.read(image)) {
      throw FootageError(path + ": decodes to " + std::to_string(i) + " images now, " +
                         std::to_string(timing.decoded_count) +
                         " when probed: has it changed since?");
    }
    if (shown_in[i].empty()) continue;
    if (!cv::imencode("." + ext, image, encoded, params)) {
      throw FootageError(path + ": image " + std::to_string(i + 1) + " cannot be encoded");
    }
    for (int n : shown_in[i]) {
      write_bytes(
          staging.temporary() + "/" +
              fs::path(sequence_file(out.pattern, options.first_number + n)).filename().string(),
          encoded);
    }
    if (progress) progress(double(i + 1) / timing.decoded_count);
  }
  long long mtime_ns = 0;
  const std::string bytes = stat_identity(path, &mtime_ns);
  const nlohmann::json record = {{"format", "kagami-conformed/1"},
                                 {"source", fs::absolute(path).lexically_normal().string()},
                                 {"source_bytes", bytes.empty() ? 0LL : std::stoll(bytes)},
                                 {"source_mtime_ns", mtime_ns},
                                 {"rate", out.rate},
                                 {"frames", out.frames},
                                 {"first_number", options.first_number},
                                 {"image_format", ext},
                                 {"method", "nearest_timestamp"},
                                 {"decoded_images", timing.decoded_count},
                                 {"mean_fps", timing.mean_fps},
                                 {"nominal_fps", timing.nominal_fps},
                                 {"source_images", out.source_images}};
  const std::string text = record.dump(1) + "\n";
  write_bytes(staging.temporary() + "/conformed.json",
              std::vector<uchar>(text.begin(), text.end()));
  staging.commit();
  return out;
}

void check_footage_image_count(const std::string& where, const std::string& path, int first_frame,
                               int expected, const std::atomic<bool>* cancel,
                               const std::function<void(double)>& progress) {
  const FootageTiming timing = probe_footage_timing(path, first_frame, cancel, progress);
  if (timing.decoded_count == expected) return;
  std::string why = " (import the footage again)";
  if (timing.variable_rate) {
    why = " (it is variable-rate video, " + timing.variable_reason +
          ": import it again to conform it)";
  }
  if (!timing.image_sequence && timing.decoded_count < timing.container_count) {
    why = " (its container says " + std::to_string(timing.container_count) +
          ": damaged or truncated?)";
  }
  throw FootageError(where + ": '" + path + "' decodes to " + std::to_string(timing.decoded_count) +
                     " images, but the shot's frame numbers were made for " +
                     std::to_string(expected) +
                     " (footage_frames): keyed frames would show the solver other images" + why);
}

}  // namespace kagami
