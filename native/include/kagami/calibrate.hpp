// Camera from the person: the footage's unknown camera (focal length, pitch, roll, height above
// the floor) recovered from a person of known height walking on a flat floor, seen by the body
// landmarks over many frames (docs/camera.md).
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/landmarks.hpp"

namespace kagami {

// The footage does not determine the camera (too few usable frames, no motion in depth, a level
// camera): one line naming what is missing.
struct CalibrationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One frame's view of an upright person: a point between the feet and one on the body's axis
// above them.
struct PersonFrame {
  int frame = 0;
  Eigen::Vector2d feet = Eigen::Vector2d::Zero();       // px: the feet's mean
  Eigen::Vector2d shoulders = Eigen::Vector2d::Zero();  // px: the shoulders' midpoint
  double size = 0;                                      // px: |shoulders - feet|
};

// Heights above the floor of the two points, as fractions of the person's standing height.
// shoulders: BlazePose's shoulder landmarks mark the shoulders' top, acromion height (0.818 of
// the standing height, Drillis & Contini), less 2 % for the walk (bent knees: a walking body is
// lower on average than a standing one); feet: the mean of both feet's ankle (0.039), heel and
// toe landmarks, a swinging foot a little above the floor. The shoulders, not the head: eyes and
// ears sit ahead of the body's axis when it is seen from the side, the shoulders' midpoint on it.
struct PersonHeights {
  double shoulders = 0.80;
  double feet = 0.05;
  double spread_m = 0.03;  // how far the shoulders rise and fall about their average, m
};

// The frames of a landmark pass that show one upright person, and why the others do not.
struct PersonSelection {
  std::vector<PersonFrame> frames;
  int total = 0;        // frames of the landmarks looked at
  int no_person = 0;    // no landmarks, or a pose-present score below min_score
  int cut_off = 0;      // head or feet outside the image (or too small to tell)
  int not_upright = 0;  // lying, bending, sitting: the body not on one upright line
};

// Picks the frames with a confident (score >= min_score), upright person whose head and feet are
// in the image, over frames [frame_begin, frame_end] of the landmarks; each foot is the mean of
// its ankle, heel and toe landmarks.
PersonSelection person_frames(const Landmarks& landmarks, int width, int height, int frame_begin,
                              int frame_end, double min_score = 0.8);

struct CameraFromPersonOptions {
  double height_m = 0;  // the person's standing height (required, > 0)
  double focal_px = 0;  // > 0: the focal length is known and held fixed
  PersonHeights heights;
  int min_frames = 10;             // fewer usable frames: refused
  double min_depth_change = 0.10;  // the person's image size must change by this share
  int bootstrap = 40;              // resamples of the frames for the spread of the estimate
  // Refused when the spread (one standard deviation over the resamples) exceeds these.
  double max_focal_sd = 0.10;                 // share of the focal length
  double max_height_sd = 0.10;                // m
  double max_angle_sd = 2.0;                  // degrees, pitch and roll
  const std::atomic<bool>* cancel = nullptr;  // true: throws Cancelled (footage.hpp)
};

// The camera's unknowns, with the conventions of docs/camera.md: pitch is the optical axis's
// angle above the horizontal (negative: looking down), roll the turn about it (positive: the
// camera's right side raised), height the camera centre's above the floor.
struct CameraParameters {
  double focal_px = 0, pitch_deg = 0, roll_deg = 0, height_m = 0;
};

struct CameraFromPerson {
  // width, height, fx = fy = focal, cx, cy at the image centre; world Z up, the floor z = 0, the
  // world origin at the person's mean ground position, the optical axis along +Y seen from above.
  Camera camera;
  CameraParameters estimate;
  CameraParameters sd;                  // standard deviation over bootstrap resamples of the frames
  bool focal_fixed = false;             // the focal length was given
  std::vector<int> frames;              // frames used, in order
  std::vector<Eigen::Vector2d> ground;  // the person's ground position per used frame (world x, y)
  std::vector<char> inlier;  // per used frame: fits within 3 sigma of the landmarks' noise
  double rms_px = 0;         // root mean square reprojection error of the inliers' points
  double depth_change = 0;   // the person's image size, largest over smallest (robust), minus 1
};

// The camera that sees `frames` (all of one person, images width x height) as a person of
// options.height_m standing upright on the floor z = 0. Throws CalibrationError naming what is
// missing when the frames do not determine it, Cancelled when options.cancel is set.
CameraFromPerson camera_from_person(const std::vector<PersonFrame>& frames, int width, int height,
                                    const CameraFromPersonOptions& options);

// The pitch and roll (degrees) of a world-to-camera rotation, in camera_from_person's conventions.
void camera_angles(const Eigen::Matrix3d& world_to_camera, double* pitch_deg, double* roll_deg);

// The standing height (floor to crown) of the person a body stands for: its rest pose's extent
// from the lowest joint or tip to the highest, over 0.984 (the default body's toe tips sit
// 0.4 x its ankle height of 0.039 above the sole); default_body(h) gives back h.
double standing_height(const Model& body);

// The footage and the landmark pass for kagami-camera and the add-on.
struct CameraFromFootageOptions {
  std::string footage;                  // a video file or an image-sequence pattern
  int first_frame = 1;                  // frame number of the footage's first image
  int frame_begin = 0, frame_end = -1;  // inclusive; frame_end < frame_begin: the whole footage
  std::string landmarks;      // "": run the pass and keep nothing; else the file to read or write
  bool remake_stale = false;  // a landmarks file that does not fit is made again (else: an error)
  LandmarkOptions landmark_options;  // models, variant, threads, progress and cancel
  CameraFromPersonOptions camera;    // cancel is taken from landmark_options
};

struct CameraFromFootage {
  CameraFromPerson result;
  PersonSelection selection;  // its frames are the candidates before the fit
  int width = 0, height = 0;
  int frame_begin = 0, frame_end = 0;
  std::string footage;  // as resolved, absolute
  bool landmarks_reused = false;
  nlohmann::json landmarks_report;  // the pass's report (empty when reused)
};

// Landmarks over the range (read from options.landmarks when it fits this footage and covers the
// range, else the pass, written there when a path is given), then camera_from_person. Throws
// FootageError, LandmarksError, CalibrationError, Cancelled.
CameraFromFootage camera_from_footage(const CameraFromFootageOptions& options);

// The kagami-camera/1 document (docs/formats.md): the camera object of the shot contract, the
// estimate, its spread and the frames used.
nlohmann::json camera_from_person_to_json(const CameraFromFootage& run,
                                          const CameraFromPersonOptions& options);

}  // namespace kagami
