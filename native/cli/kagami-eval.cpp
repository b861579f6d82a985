// kagami-eval: scores motion files against a truth file through a shot's body, camera and
// keyframes (MPJPE mm, 2-D px, jitter mm/frame^2, depth mm over non-keyframe frames).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>
#include <set>
#include <string>
#include <vector>

#include <opencv2/core/utils/logger.hpp>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/metrics.hpp"
#include "kagami/motion.hpp"

namespace {

const char* kUsage =
    "usage: kagami-eval --shot SHOT --truth TRUTH MOTION [MOTION ...] [--json]\n"
    "  Scores each MOTION (kagami-motion/1) against TRUTH over the shot's non-keyframe frames:\n"
    "  MPJPE (mm), 2-D error through the shot's camera (px), jitter (mm/frame^2) and depth\n"
    "  error (mm along the camera's viewing axis), overall and per link. --json prints one\n"
    "  JSON object {motion path: score} instead of tables.\n";

struct ShotParts {
  kagami::Model body;
  kagami::Camera camera;
  std::set<int> keyframes;
};

// Only what scoring needs from the shot: the footage is not opened.
ShotParts read_shot_parts(const std::string& path) {
  const nlohmann::json j = kagami::read_json_file(path);
  if (!j.is_object() || !j.contains("format") || j["format"] != "kagami-shot/1") {
    throw std::runtime_error(path + ": format: must be \"kagami-shot/1\"");
  }
  for (const char* key : {"body", "camera", "keyframes"}) {
    if (!j.contains(key)) throw std::runtime_error(path + ": " + key + ": missing");
  }
  ShotParts parts;
  try {
    parts.body = kagami::body_from_json(j["body"]);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  parts.camera = kagami::camera_from_json(j["camera"], path + ": camera");
  if (!j["keyframes"].is_array()) throw std::runtime_error(path + ": keyframes: must be an array");
  for (size_t i = 0; i < j["keyframes"].size(); ++i) {
    const auto& k = j["keyframes"][i];
    if (!k.is_object() || !k.contains("frame") || !k["frame"].is_number_integer() ||
        std::abs(k["frame"].get<double>()) > 1e9) {
      throw std::runtime_error(path + ": keyframes[" + std::to_string(i) +
                               "].frame: must be a whole number");
    }
    parts.keyframes.insert(k["frame"].get<int>());
  }
  return parts;
}

}  // namespace

int main(int argc, char** argv) {
  // Problems reach the user as one message of ours; OpenCV's own warnings (4.10 prints one on
  // stderr for a file that is not a video) would come before it.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
  std::string shot_path, truth_path;
  std::vector<std::string> motions;
  bool as_json = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (arg == "--json") {
      as_json = true;
    } else if ((arg == "--shot" || arg == "--truth") && i + 1 < argc) {
      (arg == "--shot" ? shot_path : truth_path) = argv[++i];
    } else if (!arg.empty() && arg[0] == '-') {
      std::fprintf(stderr, "kagami-eval: unknown or incomplete option %s\n%s", arg.c_str(), kUsage);
      return 2;
    } else {
      motions.push_back(arg);
    }
  }
  if (shot_path.empty() || truth_path.empty() || motions.empty()) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  try {
    const ShotParts shot = read_shot_parts(shot_path);
    const kagami::Motion truth = kagami::read_motion(truth_path, shot.body);
    nlohmann::json all = nlohmann::json::object();
    for (const auto& path : motions) {
      const kagami::Motion motion = kagami::read_motion(path, shot.body);
      const kagami::Score score =
          kagami::score_motion(shot.body, shot.camera, shot.keyframes, truth, motion);
      if (as_json) {
        all[path] = kagami::score_to_json(score);
      } else {
        std::printf("%s\n%s\n", path.c_str(), kagami::score_table(score).c_str());
      }
    }
    if (as_json) std::cout << all.dump(1) << std::endl;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kagami-eval: %s\n", e.what());
    return 1;
  }
  return 0;
}
