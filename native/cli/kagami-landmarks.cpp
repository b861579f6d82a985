// kagami-landmarks: runs a shot's frames through the body-landmark network into a
// kagami-landmarks/1 file (docs/formats.md, docs/landmarks.md).
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <string>

#include "kagami/footage.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/shot.hpp"
#include "kagami/version.hpp"

namespace {

std::atomic<bool> interrupted{false};
void on_signal(int) { interrupted = true; }

void usage(FILE* out) {
  std::fprintf(out,
               "usage: kagami-landmarks SHOT -o LANDMARKS [--model lite|full|heavy] [--models DIR]\n"
               "                        [--threads N] [--quiet]\n"
               "Runs every frame of the shot's range through BlazePose's landmark network and\n"
               "writes a kagami-landmarks/1 file.\n"
               "  --model    the landmark network (default full)\n"
               "  --models   folder of the .onnx models (default $KAGAMI_MODELS, else %s)\n"
               "  --threads  frames run at once (default: OpenCV's thread count)\n"
               "Progress goes to stderr, the summary to stdout.\n",
               kagami::default_models_dir().c_str());
}

// "3, 7-9, 12": frame numbers as runs.
std::string frame_runs(const nlohmann::json& frames) {
  std::string out;
  for (size_t i = 0; i < frames.size();) {
    size_t j = i;
    while (j + 1 < frames.size() && frames[j + 1].get<int>() == frames[j].get<int>() + 1) ++j;
    if (!out.empty()) out += ", ";
    out += std::to_string(frames[i].get<int>());
    if (j > i) out += "-" + std::to_string(frames[j].get<int>());
    i = j + 1;
  }
  return out;
}

// Progress on stderr: the model loading, then about every second.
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

bool need_value(int i, int argc, const std::string& flag) {
  if (i < argc) return true;
  std::fprintf(stderr, "kagami-landmarks: %s needs a value (see --help)\n", flag.c_str());
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  std::string shot_path, out_path;
  kagami::LandmarkOptions options;
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("kagami-landmarks %s\n", kagami::version());
      return 0;
    } else if (a == "-o" || a == "--output") {
      if (!need_value(++i, argc, a)) return 2;
      out_path = argv[i];
    } else if (a == "--model") {
      if (!need_value(++i, argc, a)) return 2;
      options.variant = argv[i];
    } else if (a == "--models") {
      if (!need_value(++i, argc, a)) return 2;
      options.models_dir = argv[i];
    } else if (a == "--threads") {
      if (!need_value(++i, argc, a)) return 2;
      options.threads = std::atoi(argv[i]);
      if (options.threads < 1) {
        std::fprintf(stderr, "kagami-landmarks: --threads needs a number >= 1\n");
        return 2;
      }
    } else if (a == "--quiet") {
      quiet = true;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "kagami-landmarks: unknown option '%s' (see --help)\n", a.c_str());
      return 2;
    } else if (shot_path.empty()) {
      shot_path = a;
    } else {
      std::fprintf(stderr, "kagami-landmarks: more than one shot file given ('%s')\n", a.c_str());
      return 2;
    }
  }
  if (shot_path.empty() || out_path.empty()) {
    usage(stderr);
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  options.cancel = &interrupted;
  if (!quiet) options.progress = progress_printer();
  try {
    const kagami::Shot shot = kagami::load_shot(shot_path);
    const kagami::Landmarks landmarks = kagami::run_landmarks(shot, options);
    kagami::write_landmarks(out_path, landmarks);
    const nlohmann::json& r = landmarks.report;
    const nlohmann::json& none = r["no_person_frames"];
    if (!none.empty()) {
      std::fprintf(stderr, "note: no person found on frames %s (score 0, no landmarks)\n",
                   frame_runs(none).c_str());
    }
    std::printf("wrote %s: %zu frames, mean score %.3f, detector run on %d frames, "
                "no person on %zu, %.1f frames/s (%s, %d threads)\n",
                out_path.c_str(), landmarks.frames.size(), r["mean_score"].get<double>(),
                r["detector_runs"].get<int>(), none.size(),
                r["frames_per_second"].get<double>(), options.variant.c_str(),
                r["threads"].get<int>());
    return 0;
  } catch (const kagami::Cancelled&) {
    std::fprintf(stderr, "kagami-landmarks: cancelled; %s not written\n", out_path.c_str());
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
