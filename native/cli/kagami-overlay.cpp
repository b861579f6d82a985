// kagami-overlay: draws a motion's cylinder body over the shot's footage and writes a video, to
// see at a glance how well a solve sits on the person (the demo's output until dressing lands).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "kagami/atomic_file.hpp"
#include "kagami/footage.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace {

const char* kUsage =
    "usage: kagami-overlay SHOT MOTION -o VIDEO [--truth TRUTH] [--png-dir DIR]\n"
    "  Draws MOTION's cylinder body (filled, translucent) over the footage of SHOT and writes\n"
    "  VIDEO (.mp4 or .avi). With --truth, the true joints are drawn as white dots as well.\n"
    "  --png-dir also writes every frame as DIR/frame_NNNN.png.\n";

// A colour per link: left side warm, right side cool, trunk green.
cv::Scalar link_colour(const std::string& name) {
  if (name.size() > 2 && name.compare(name.size() - 2, 2, "_l") == 0) return {40, 120, 255};
  if (name.size() > 2 && name.compare(name.size() - 2, 2, "_r") == 0) return {255, 160, 40};
  return {80, 220, 80};
}

// The outline of a cylinder's silhouette: the two end discs' extreme points across the axis as
// seen from the camera, which is what the solver's z-buffer of cylinders shows.
bool cylinder_polygon(const kagami::Camera& cam, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      double ra, double rb, std::vector<cv::Point>& poly, double& depth) {
  const Eigen::Vector3d axis = b - a;
  if (axis.norm() < 1e-9) return false;
  const Eigen::Vector3d mid = 0.5 * (a + b);
  Eigen::Vector3d side = axis.cross(mid - cam.position());
  if (side.norm() < 1e-9) side = axis.unitOrthogonal();
  side.normalize();
  const int steps = 10;
  std::vector<Eigen::Vector3d> rim;
  // Half circle around each end, so that the caps look rounded.
  const Eigen::Vector3d along = axis.normalized();
  for (int k = 0; k <= steps; ++k) {
    const double t = M_PI * k / steps;
    rim.push_back(b + rb * (std::cos(t) * side + std::sin(t) * along));
  }
  for (int k = 0; k <= steps; ++k) {
    const double t = M_PI * k / steps;
    rim.push_back(a + ra * (-std::cos(t) * side - std::sin(t) * along));
  }
  poly.clear();
  for (const auto& p : rim) {
    double u, v, z;
    if (!cam.project<double>(p, &u, &v, &z)) return false;
    poly.emplace_back(static_cast<int>(std::lround(u * 16)), static_cast<int>(std::lround(v * 16)));
  }
  depth = cam.to_camera<double>(mid).z();
  return true;
}

cv::Mat read_colour_frame(cv::VideoCapture& video, const kagami::Shot& shot, int frame) {
  cv::Mat image;
  if (kagami::is_image_sequence(shot.footage_path)) {
    image = cv::imread(kagami::sequence_file(shot.footage_path, frame), cv::IMREAD_COLOR);
  } else {
    video.read(image);
  }
  if (image.empty()) {
    throw std::runtime_error(shot.footage_path + ": frame " + std::to_string(frame) +
                             " cannot be read");
  }
  return image;
}

}  // namespace

int main(int argc, char** argv) {
  // Problems reach the user as one message of ours; OpenCV's own warnings (4.10 prints one on
  // stderr for a file that is not a video) would come before it.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
  std::vector<std::string> positional;
  std::string output, truth_path, png_dir;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (arg == "-o" && i + 1 < argc) {
      output = argv[++i];
    } else if (arg == "--truth" && i + 1 < argc) {
      truth_path = argv[++i];
    } else if (arg == "--png-dir" && i + 1 < argc) {
      png_dir = argv[++i];
    } else if (!arg.empty() && arg[0] == '-') {
      std::fprintf(stderr, "kagami-overlay: unknown or incomplete option %s\n%s", arg.c_str(),
                   kUsage);
      return 2;
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.size() != 2 || output.empty()) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  try {
    const kagami::Shot shot = kagami::load_shot(positional[0]);
    const kagami::Motion motion = kagami::read_motion(positional[1], shot.body);
    kagami::Motion truth;
    if (!truth_path.empty()) truth = kagami::read_motion(truth_path, shot.body);

    cv::VideoCapture video;
    if (!kagami::is_image_sequence(shot.footage_path)) {
      if (!video.open(shot.footage_path)) {
        throw std::runtime_error(shot.footage_path + ": cannot be opened as a video");
      }
      video.set(cv::CAP_PROP_POS_FRAMES, motion.frames.front().frame - shot.first_frame);
    }
    if (!png_dir.empty()) {
      std::error_code error;
      std::filesystem::create_directories(png_dir, error);
      if (error)
        throw std::runtime_error(png_dir + ": cannot be created (" + error.message() + ")");
    }
    const cv::Size size(shot.camera.width, shot.camera.height);
    // Encoded beside the target under the same extension (OpenCV picks the container by it).
    kagami::AtomicFile video_file(output);
    cv::VideoWriter writer(video_file.temporary(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'),
                           shot.fps, size);
    if (!writer.isOpened()) throw std::runtime_error(output + ": cannot be written as a video");

    const auto& links = shot.body.links;
    kagami::Kinematics kin;
    int written = 0;
    for (const auto& mf : motion.frames) {
      cv::Mat image = read_colour_frame(video, shot, mf.frame);
      if (image.size() != size) cv::resize(image, image, size);
      kagami::forward_kinematics(shot.body, mf.pose, kin);
      // Far cylinders first, so nearer ones cover them as the solver's z-buffer does.
      std::vector<std::pair<double, int>> order;
      std::vector<std::vector<cv::Point>> polys(links.size());
      for (size_t i = 0; i < links.size(); ++i) {
        double depth;
        if (cylinder_polygon(shot.camera, kin.joint[i], kin.tip[i], links[i].radius_joint,
                             links[i].radius_tip, polys[i], depth)) {
          order.emplace_back(-depth, static_cast<int>(i));
        }
      }
      std::sort(order.begin(), order.end());
      cv::Mat layer = image.clone();
      for (const auto& [neg_depth, i] : order) {
        (void)neg_depth;
        cv::fillPoly(layer, std::vector<std::vector<cv::Point>>{polys[i]},
                     link_colour(links[i].name), cv::LINE_AA, 4);
        cv::polylines(layer, std::vector<std::vector<cv::Point>>{polys[i]}, true, {20, 20, 20}, 1,
                      cv::LINE_AA, 4);
      }
      cv::addWeighted(layer, 0.45, image, 0.55, 0, image);
      if (const kagami::MotionFrame* tf = truth.find(mf.frame)) {
        for (const auto& p : tf->joints) {
          double u, v;
          if (shot.camera.project<double>(p, &u, &v)) {
            cv::circle(image, cv::Point(int(u * 16), int(v * 16)), 3 * 16, {255, 255, 255}, -1,
                       cv::LINE_AA, 4);
          }
        }
      }
      cv::putText(image, "frame " + std::to_string(mf.frame), {8, 20}, cv::FONT_HERSHEY_SIMPLEX,
                  0.5, {255, 255, 255}, 1, cv::LINE_AA);
      writer.write(image);
      if (!png_dir.empty()) {
        char name[64];
        std::snprintf(name, sizeof name, "/frame_%04d.png", mf.frame);
        std::vector<uchar> png;
        if (!cv::imencode(".png", image, png))
          throw std::runtime_error(png_dir + name + ": cannot be encoded");
        kagami::write_file_atomically(png_dir + name, std::string(png.begin(), png.end()));
      }
      ++written;
    }
    writer.release();
    video_file.commit();
    std::fprintf(stderr, "kagami-overlay: wrote %d frames to %s\n", written, output.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kagami-overlay: %s\n", e.what());
    return 1;
  }
  return 0;
}
