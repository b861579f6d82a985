// kagami-camera: the footage's camera (focal length, pitch, roll, height above the floor) from a
// person of known height walking in it, as a kagami-camera/1 file (docs/camera.md).
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <string>

#include "kagami/calibrate.hpp"
#include "kagami/footage.hpp"
#include "kagami/motion.hpp"
#include "kagami/version.hpp"

namespace {

std::atomic<bool> interrupted{false};
void on_signal(int) { interrupted = true; }

void usage(FILE* out) {
  std::fprintf(
      out,
      "usage: kagami-camera FOOTAGE --height METRES -o CAMERA.json [--frames A B]\n"
      "                     [--first-frame F] [--landmarks FILE] [--focal PX]\n"
      "                     [--model lite|full|heavy] [--models DIR] [--threads N] [--quiet]\n"
      "Recovers the camera of FOOTAGE (a video or an image-sequence pattern) from the person\n"
      "walking in it, of the given standing height, on a flat floor; writes a kagami-camera/1\n"
      "file whose \"camera\" is a shot's camera (world Z up, the floor z = 0).\n"
      "  --height       the person's standing height in metres (required)\n"
      "  --frames       the frames to use (default: all of the footage)\n"
      "  --first-frame  the frame number of the footage's first image (default 1)\n"
      "  --landmarks    a kagami-landmarks/1 file of this footage to use; when it does not\n"
      "                 exist, the landmark pass writes it\n"
      "  --focal        the focal length in pixels when it is known (then held fixed)\n"
      "  --model        the landmark network (default full)\n"
      "  --models       folder of the .onnx models (default $KAGAMI_MODELS, else %s)\n"
      "  --threads      frames run at once (default: OpenCV's thread count)\n"
      "Progress goes to stderr, the result to stdout.\n",
      kagami::default_models_dir().c_str());
}

bool need_values(int i, int count, int argc, const std::string& flag) {
  if (i + count <= argc) return true;
  std::fprintf(stderr, "kagami-camera: %s needs %s (see --help)\n", flag.c_str(),
               count == 1 ? "a value" : "two values");
  return false;
}

bool parse_int(const char* text, int* out) {
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (end == text || *end) return false;
  *out = static_cast<int>(v);
  return true;
}

bool parse_double(const char* text, double* out) {
  char* end = nullptr;
  *out = std::strtod(text, &end);
  return end != text && !*end && std::isfinite(*out);
}

std::function<void(const kagami::LandmarkProgress&)> progress_printer() {
  auto last = std::make_shared<std::chrono::steady_clock::time_point>();
  return [last](const kagami::LandmarkProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (p.stage == "models") {
      std::fprintf(stderr, "loading the landmark networks\n");
    } else if (now - *last > std::chrono::seconds(1) || p.done == p.total) {
      std::fprintf(stderr, "landmarks: %d / %d frames (%3.0f%%)\n", p.done, p.total,
                   100 * p.fraction);
      *last = now;
    }
  };
}

void print_result(const kagami::CameraFromFootage& run, const std::string& out_path) {
  const kagami::CameraFromPerson& r = run.result;
  const kagami::CameraParameters& e = r.estimate;
  const kagami::CameraParameters& sd = r.sd;
  const double fov = 2 * std::atan(0.5 * run.width / e.focal_px) * 180 / M_PI;
  std::printf("wrote %s: %zu of %d frames used (%s)\n", out_path.c_str(), r.frames.size(),
              run.selection.total, run.landmarks_reused ? "landmarks reused" : "landmarks found");
  if (r.focal_fixed) {
    std::printf("  focal length %.1f px (given), %.1f degrees across\n", e.focal_px, fov);
  } else {
    std::printf("  focal length %.1f px +- %.1f (%.1f degrees across)\n", e.focal_px, sd.focal_px,
                fov);
  }
  std::printf("  camera height %.3f m +- %.3f, pitch %.2f +- %.2f, roll %.2f +- %.2f degrees\n",
              e.height_m, sd.height_m, e.pitch_deg, sd.pitch_deg, e.roll_deg, sd.roll_deg);
  std::printf("  reprojection %.1f px rms; the person's image height changes by %.0f %%\n",
              r.rms_px, 100 * r.depth_change);
}

}  // namespace

int main(int argc, char** argv) {
  kagami::CameraFromFootageOptions o;
  std::string out_path;
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("kagami-camera %s\n", kagami::version());
      return 0;
    } else if (a == "-o" || a == "--output") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      out_path = argv[++i];
    } else if (a == "--height") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      if (!parse_double(argv[++i], &o.camera.height_m) || o.camera.height_m <= 0) {
        std::fprintf(stderr, "kagami-camera: --height needs a height in metres above 0\n");
        return 2;
      }
    } else if (a == "--frames") {
      if (!need_values(i + 1, 2, argc, a)) return 2;
      if (!parse_int(argv[i + 1], &o.frame_begin) || !parse_int(argv[i + 2], &o.frame_end) ||
          o.frame_end < o.frame_begin) {
        std::fprintf(stderr, "kagami-camera: --frames needs two frame numbers A <= B\n");
        return 2;
      }
      i += 2;
    } else if (a == "--first-frame") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      if (!parse_int(argv[++i], &o.first_frame)) {
        std::fprintf(stderr, "kagami-camera: --first-frame needs a frame number\n");
        return 2;
      }
    } else if (a == "--landmarks") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      o.landmarks = argv[++i];
    } else if (a == "--focal") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      if (!parse_double(argv[++i], &o.camera.focal_px) || o.camera.focal_px <= 0) {
        std::fprintf(stderr, "kagami-camera: --focal needs a focal length in pixels above 0\n");
        return 2;
      }
    } else if (a == "--model") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      o.landmark_options.variant = argv[++i];
    } else if (a == "--models") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      o.landmark_options.models_dir = argv[++i];
    } else if (a == "--threads") {
      if (!need_values(i + 1, 1, argc, a)) return 2;
      if (!parse_int(argv[++i], &o.landmark_options.threads) || o.landmark_options.threads < 1) {
        std::fprintf(stderr, "kagami-camera: --threads needs a number >= 1\n");
        return 2;
      }
    } else if (a == "--quiet") {
      quiet = true;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "kagami-camera: unknown option '%s' (see --help)\n", a.c_str());
      return 2;
    } else if (o.footage.empty()) {
      o.footage = a;
    } else {
      std::fprintf(stderr, "kagami-camera: more than one footage given ('%s')\n", a.c_str());
      return 2;
    }
  }
  if (o.footage.empty() || out_path.empty() || o.camera.height_m <= 0) {
    if (!o.footage.empty() && !out_path.empty()) {
      std::fprintf(stderr, "kagami-camera: --height (the person's height in metres) is required\n");
    } else {
      usage(stderr);
    }
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  o.landmark_options.cancel = &interrupted;
  if (!quiet) o.landmark_options.progress = progress_printer();
  try {
    const kagami::CameraFromFootage run = kagami::camera_from_footage(o);
    kagami::write_json_atomically(out_path, kagami::camera_from_person_to_json(run, o.camera));
    print_result(run, out_path);
    return 0;
  } catch (const kagami::Cancelled&) {
    std::fprintf(stderr, "kagami-camera: cancelled; %s not written\n", out_path.c_str());
    return 130;
  } catch (const kagami::CalibrationError& e) {
    const std::string why = e.what();
    const bool focal = why.find("give the focal length") != std::string::npos;
    std::fprintf(stderr, "kagami-camera: %s: %s%s\n", o.footage.c_str(), why.c_str(),
                 focal ? " (--focal PX)" : "");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kagami-camera: %s\n", e.what());
    return 1;
  }
}
