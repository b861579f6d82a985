// kagami-solve: solves a shot file into a motion file (DESIGN.md command-line contract).
#include <malloc.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>

#include <opencv2/core/utils/logger.hpp>

#include "kagami/footage.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "kagami/solver.hpp"
#include "kagami/version.hpp"

namespace {

std::atomic<bool> interrupted{false};
void on_signal(int) { interrupted = true; }

void usage(FILE* out) {
  std::fprintf(out,
               "usage: kagami-solve SHOT -o MOTION [--interpolate-only] [--mode default|paper]\n"
               "                    [--set KEY=JSON]... [--landmarks FILE] [--models DIR] [--quiet]\n"
               "Solves the person's motion in a kagami-shot/1 file into a kagami-motion/1 file.\n"
               "  --interpolate-only  write the keyframe spline alone (the baseline)\n"
               "  --mode              solver preset (default: the shot's, else \"default\")\n"
               "  --set KEY=JSON      override one solver setting, e.g. --set alpha=1e-6\n"
               "  --landmarks FILE    the body landmarks (kagami-landmarks/1) the landmark term uses:\n"
               "                      read when fresh for the shot, else made and written there\n"
               "                      (default: SHOT's name with .landmarks.json)\n"
               "  --models DIR        the landmark networks' folder (default: the build's models)\n"
               "Progress (level, iteration, cost) goes to stderr.\n");
}

}  // namespace

int main(int argc, char** argv) {
  // Problems reach the user as one message of ours; OpenCV's own warnings (4.10 prints one on
  // stderr for a file that is not a video) would come before it.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
  // A solve allocates and frees large blocks over and over (image pyramids, optical flows, each
  // Ceres problem's Jacobian); by default glibc hands them back to the kernel and faults them in
  // again, page by page. Kept in the process instead, which on `walk2` (keys every 20, median
  // of three) saves about a tenth of the wall time and a third of the system time for 50 MB more
  // peak memory.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
  std::string shot_path, motion_path, mode, landmarks_path, models_dir;
  bool interpolate_only = false, quiet = false;
  nlohmann::json overrides = nlohmann::json::object();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("kagami-solve %s\n", kagami::version());
      return 0;
    } else if (a == "-o" || a == "--output") {
      if (++i >= argc) {
        std::fprintf(stderr, "kagami-solve: %s needs a file name\n", a.c_str());
        return 2;
      }
      motion_path = argv[i];
    } else if (a == "--interpolate-only") {
      interpolate_only = true;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--landmarks" || a == "--models") {
      if (++i >= argc) {
        std::fprintf(stderr, "kagami-solve: %s needs a path\n", a.c_str());
        return 2;
      }
      (a == "--landmarks" ? landmarks_path : models_dir) = argv[i];
    } else if (a == "--mode") {
      if (++i >= argc) {
        std::fprintf(stderr, "kagami-solve: --mode needs default or paper\n");
        return 2;
      }
      mode = argv[i];
    } else if (a == "--set") {
      const std::string kv = ++i < argc ? argv[i] : "";
      const size_t eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) {
        std::fprintf(stderr, "kagami-solve: --set needs KEY=JSON, got '%s'\n", kv.c_str());
        return 2;
      }
      try {
        overrides[kv.substr(0, eq)] = nlohmann::json::parse(kv.substr(eq + 1));
      } catch (const std::exception&) {
        overrides[kv.substr(0, eq)] = kv.substr(eq + 1);  // a bare word: a string setting
      }
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "kagami-solve: unknown option '%s' (see --help)\n", a.c_str());
      return 2;
    } else if (shot_path.empty()) {
      shot_path = a;
    } else {
      std::fprintf(stderr, "kagami-solve: more than one shot file given ('%s')\n", a.c_str());
      return 2;
    }
  }
  if (shot_path.empty() || motion_path.empty()) {
    usage(stderr);
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    const kagami::Shot shot = kagami::load_shot(shot_path);
    const kagami::SolverSettings settings = kagami::resolve_settings(shot, mode, overrides);
    kagami::SolveOptions options;
    options.interpolate_only = interpolate_only;
    options.cancel = &interrupted;
    options.models_dir = models_dir;
    options.landmarks_path = landmarks_path;
    if (landmarks_path.empty()) {
      const std::string base = shot_path.size() > 5 && shot_path.substr(shot_path.size() - 5) == ".json"
                                   ? shot_path.substr(0, shot_path.size() - 5)
                                   : shot_path;
      options.landmarks_path = base + ".landmarks.json";
    }
    int last_level = -2, last_sweep = -2, last_pyramid = -2;
    bool tracks_said = false;
    std::string last_stage;
    int last_window = 0;
    if (!quiet) {
      options.progress = [&](const kagami::SolveProgress& p) {
        if (p.windows > 1 && p.window != last_window - 1) {
          std::fprintf(stderr, "window %d of %d: frames %d-%d\n", p.window + 1, p.windows,
                       p.window_begin, p.window_end);
          last_window = p.window + 1;
          last_level = last_sweep = last_pyramid = -2;
          tracks_said = false;
          last_stage.clear();
        }
        if (p.stage == "solve") {
          if (p.level != last_level || p.sweep != last_sweep || p.pyramid != last_pyramid) {
            if (p.level < 0) {
              std::fprintf(stderr, "joint refinement of every link\n");
            } else {
              std::fprintf(stderr, "pyramid %d sweep %d level %d\n", p.pyramid, p.sweep, p.level);
            }
            last_level = p.level;
            last_sweep = p.sweep;
            last_pyramid = p.pyramid;
          }
          if (p.level < 0) {
            std::fprintf(stderr, "  joint iteration %d cost %.6g (%3.0f%%)\n", p.iteration, p.cost,
                         100 * p.fraction);
          } else {
            std::fprintf(stderr, "  level %d iteration %d cost %.6g (%3.0f%%)\n", p.level,
                         p.iteration, p.cost, 100 * p.fraction);
          }
        } else if (p.stage == "footage" && p.fraction == 0) {
          std::fprintf(stderr, "reading footage %s\n", shot.footage_path.c_str());
        } else if (p.stage == "tracks" && !tracks_said) {
          std::fprintf(stderr, "tracking points by optical flow\n");
          tracks_said = true;
        } else if (p.stage == "tracks" && last_stage == "solve") {
          // retrack: the second, full-size tracking pass before the joint refinement
          std::fprintf(stderr, "tracking points again, the flow started from the motion so far\n");
          last_level = -2;
        }
        last_stage = p.stage;
      };
    }
    const kagami::Motion motion = kagami::solve_motion(shot, settings, options);
    kagami::write_motion(motion_path, shot.body, motion);
    if (!quiet) {
      std::fprintf(stderr, "wrote %s: %zu frames in %.2f s\n", motion_path.c_str(),
                   motion.frames.size(), motion.report.value("seconds", 0.0));
      // Links no point track reaches between two keys (docs/solver.md, the report).
      for (const auto& u : motion.report.value("unseen_at_keys", nlohmann::json::array()))
        std::fprintf(stderr, "note: %s\n", u.value("message", "").c_str());
    }
    return 0;
  } catch (const kagami::Cancelled&) {
    std::fprintf(stderr, "kagami-solve: cancelled; %s not written\n", motion_path.c_str());
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
