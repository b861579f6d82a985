// kagami-bench-solve: the solver benchmark. For each clip directory (shot.json + truth.json):
// keys re-taken from the truth every K frames, optionally an occluder pasted across the footage;
// kagami-solve run as a whole process for --interpolate-only, --mode paper and the default;
// scored with the metrics library; a markdown table with MPJPE, 2-D error, jitter and speed.
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "kagami/footage.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "kagami/version.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Variant {
  int key_every;
  bool occluder;
  std::string name() const {
    return "keys every " + std::to_string(key_every) + (occluder ? ", occluder" : "");
  }
};

struct Row {
  std::string clip, variant, method;
  kagami::Score score;
  double seconds = 0;
  int frames = 0;
};

// Writes the footage with a textured vertical bar crossing the image from left to right over
// the range (in front of everything) as a PNG sequence; returns its pattern.
std::string occluded_footage(const kagami::Shot& shot, const fs::path& dir) {
  fs::create_directories(dir);
  const kagami::Footage footage = kagami::read_footage(shot.footage_path, shot.first_frame,
                                                       shot.frame_begin, shot.frame_end, 0);
  const int n = footage.frame_count();
  const int width = footage.width, half = std::max(4, width / 14);
  footage.each([&](int frame, const kagami::FootageImage& image) {
    const int i = frame - footage.frame_begin;
    cv::Mat img;
    kagami::Footage::grey_at(image, 0).convertTo(img, CV_8U, 255.0);
    const double t = n > 1 ? double(i) / (n - 1) : 0.5;
    const int centre = static_cast<int>(-half + t * (width + 2 * half));
    for (int y = 0; y < img.rows; ++y) {
      for (int x = std::max(0, centre - half); x < std::min(width, centre + half); ++x) {
        const double v = 0.45 + 0.25 * std::sin(0.35 * y) * std::cos(0.5 * (x - centre));
        img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(255 * v);
      }
    }
    char name[32];
    std::snprintf(name, sizeof name, "%05d.png", i + shot.first_frame);
    cv::imwrite((dir / name).string(), img);
  });
  return (dir / "%05d.png").string();
}

// Runs kagami-solve as a whole process; returns the wall time in seconds.
double run_solver(const std::string& solver, const std::string& shot, const std::string& motion,
                  const std::string& args) {
  const std::string cmd = "'" + solver + "' '" + shot + "' -o '" + motion + "' --quiet " + args;
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(cmd.c_str());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error("kagami-solve failed: " + cmd);
  }
  return seconds;
}

std::string cpu_model() {
  FILE* p = ::popen("lscpu 2>/dev/null | sed -n 's/^Model name:[ \\t]*//p' | head -1", "r");
  if (!p) return "unknown CPU";
  char buf[256] = {0};
  if (!std::fgets(buf, sizeof buf, p)) buf[0] = 0;
  ::pclose(p);
  std::string s = buf;
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s.empty() ? "unknown CPU" : s;
}

void usage() {
  std::fprintf(
      stderr,
      "usage: kagami-bench-solve CLIP_DIR... [--keys 10,20] [--occluder-keys 20]\n"
      "                          [--methods interpolate,paper,default] [--set KEY=JSON]...\n"
      "                          [--work DIR] [--json FILE]\n"
      "Each CLIP_DIR holds shot.json and truth.json. Prints a markdown table per clip.\n");
}

std::vector<int> int_list(const std::string& s) {
  std::vector<int> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(std::stoi(item));
  }
  return out;
}

std::vector<std::string> word_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> clips;
  std::vector<int> keys = {10, 20}, occluder_keys = {20};
  std::vector<std::string> methods = {"interpolate", "paper", "default"};
  std::string work, json_out, extra;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (++i >= argc) {
        usage();
        std::exit(2);
      }
      return argv[i];
    };
    if (a == "--keys") {
      keys = int_list(value());
    } else if (a == "--occluder-keys") {
      occluder_keys = int_list(value());
    } else if (a == "--methods") {
      methods = word_list(value());
    } else if (a == "--work") {
      work = value();
    } else if (a == "--json") {
      json_out = value();
    } else if (a == "--set") {
      extra += " --set '" + value() + "'";
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "kagami-bench-solve: unknown option '%s'\n", a.c_str());
      return 2;
    } else {
      clips.push_back(a);
    }
  }
  if (clips.empty()) {
    usage();
    return 2;
  }
  const std::string solver = (fs::path(argv[0]).parent_path() / "kagami-solve").string();
  const fs::path root = work.empty() ? fs::temp_directory_path() /
                                           ("kagami-bench-solve-" + std::to_string(::getpid()))
                                     : fs::absolute(work);  // the shots name files in it
  std::vector<Row> rows;
  json all = json::array();
  try {
    for (const std::string& clip : clips) {
      const kagami::Shot shot = kagami::load_shot(clip + "/shot.json");
      const kagami::Motion truth = kagami::read_motion(clip + "/truth.json", shot.body);
      const std::string clip_name =
          fs::path(clip).lexically_normal().filename().string().empty()
              ? fs::path(clip).lexically_normal().parent_path().filename().string()
              : fs::path(clip).lexically_normal().filename().string();
      std::vector<Variant> variants;
      for (int k : keys) variants.push_back({k, false});
      for (int k : occluder_keys) variants.push_back({k, true});
      std::string occluded_pattern;
      for (const Variant& v : variants) {
        const fs::path dir = root / clip_name /
                             ("k" + std::to_string(v.key_every) + (v.occluder ? "-occluder" : ""));
        fs::create_directories(dir);
        json doc = kagami::shot_keyed_from_truth(shot, truth, v.key_every);
        if (v.occluder) {
          if (occluded_pattern.empty()) {
            occluded_pattern = occluded_footage(shot, root / clip_name / "occluded");
          }
          doc["footage"] = occluded_pattern;
        }
        const std::string shot_path = (dir / "shot.json").string();
        kagami::write_json_atomically(shot_path, doc);
        const kagami::Shot rekeyed = kagami::load_shot(shot_path);
        std::set<int> key_set;
        for (const auto& k : rekeyed.keyframes) key_set.insert(k.frame);
        for (const std::string& method : methods) {
          const std::string motion_path = (dir / (method + ".json")).string();
          std::string args = method == "interpolate" ? "--interpolate-only"
                             : method == "paper"     ? "--mode paper"
                                                     : "--mode default";
          if (method != "interpolate") args += extra;
          std::fprintf(stderr, "%s, %s: %s\n", clip_name.c_str(), v.name().c_str(), method.c_str());
          Row row;
          row.clip = clip_name;
          row.variant = v.name();
          row.method = method;
          row.seconds = run_solver(solver, shot_path, motion_path, args);
          row.frames = shot.frame_end - shot.frame_begin + 1;
          const kagami::Motion solved = kagami::read_motion(motion_path, shot.body);
          row.score = kagami::score_motion(shot.body, shot.camera, key_set, truth, solved);
          rows.push_back(row);
          all.push_back({{"clip", row.clip},
                         {"variant", row.variant},
                         {"method", row.method},
                         {"seconds", row.seconds},
                         {"frames", row.frames},
                         {"fps", row.frames / row.seconds},
                         {"score", kagami::score_to_json(row.score)}});
        }
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kagami-bench-solve: %s\n", e.what());
    return 1;
  }

  std::printf(
      "Solver benchmark, kagami %s, %s (%u hardware threads), whole kagami-solve "
      "process.\n\n",
      kagami::version(), cpu_model().c_str(), std::thread::hardware_concurrency());
  std::string current;
  for (const Row& r : rows) {
    if (r.clip != current) {
      current = r.clip;
      std::printf("\n### %s\n\n", r.clip.c_str());
      std::printf(
          "| keys | method | MPJPE mm | × baseline | depth mm | body depth mm | 2-D px | "
          "jitter mm/f² | s | frames/s |\n");
      std::printf("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    }
    // The baseline: the same clip and variant solved with --interpolate-only, when it was run.
    std::string ratio = "";
    for (const Row& b : rows) {
      if (b.clip == r.clip && b.variant == r.variant && b.method == "interpolate") {
        char text[32];
        std::snprintf(text, sizeof text, "%.2f", r.score.mpjpe_mm / b.score.mpjpe_mm);
        ratio = text;
      }
    }
    std::printf("| %s | %s | %.1f | %s | %.1f | %.1f | %.2f | %.2f | %.2f | %.1f |\n",
                r.variant.c_str(), r.method.c_str(), r.score.mpjpe_mm, ratio.c_str(),
                r.score.depth_mm, r.score.offset_depth_mm, r.score.error_2d_px, r.score.jitter_mm,
                r.seconds, r.frames / r.seconds);
  }
  if (!json_out.empty()) kagami::write_json_atomically(json_out, all);
  if (work.empty()) fs::remove_all(root);
  return 0;
}
