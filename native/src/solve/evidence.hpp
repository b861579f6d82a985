// What the footage shows, as the terms read it, made without a solve: the fitted level's blurred
// images, the median background, foreground masks and likelihoods, and the background pull's masks.
// `cancel` (may be null) is checked between rows and frames; Cancelled is thrown.
#pragma once

#include <atomic>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "kagami/camera.hpp"
#include "kagami/footage.hpp"
#include "kagami/settings.hpp"
#include "solve/photometric.hpp"

namespace kagami {

// The camera does not move (one camera per shot): the per-pixel, per-channel median of up to 31
// frames spread over the range is the background wherever the person moves on. `frames` are the
// range's images (CV_32F, any number of channels).
cv::Mat median_background(const std::vector<cv::Mat>& frames, const std::atomic<bool>* cancel);

// Foreground masks (CV_8U 255/0) of every frame at pyramid level `pyramid`, from the footage's
// colour images: a pixel is foreground when its colour differs from the median background by more
// than `tau` (Euclidean, 0-1 BGR) after a light blur; an opening removes specks of noise and
// compression.
std::vector<cv::Mat> foreground_masks(const Footage& footage, int pyramid, double tau,
                                      const std::atomic<bool>* cancel);

// Per frame of pyramid level `pyramid`: the image sampled by the photometric terms (blurred by
// settings.blur), the foreground likelihood (settings.foreground > 0) and the silhouette's masks
// (settings.silhouette > 0).
struct FittedImages {
  Camera camera;  // of the pyramid level
  std::vector<std::unique_ptr<ImageSampler>> images, foreground;
  std::vector<cv::Mat> masks;
  const ImageSampler& image(int fi) const { return *images[fi]; }
};
FittedImages fitted_images(const Camera& full, const Footage& footage, int pyramid,
                           const SolverSettings& settings, const std::atomic<bool>* cancel);

// The background pull's evidence (background_pull > 0), at the first pyramid level at most 500 px
// wide: per frame the foreground masks, and where a background pixel is trusted (a pixel foreground
// in more than background_pull_share of the range may be the person, standing).
struct BackgroundPull {
  Camera camera;
  std::vector<cv::Mat> foreground;  // per frame, CV_8U 255/0
  cv::Mat trusted;                  // CV_8U 255 where a background pixel is trusted
};
BackgroundPull background_pull_masks(const Camera& full, const Footage& footage, int level,
                                     const SolverSettings& settings,
                                     const std::atomic<bool>* cancel);

// One frame's pull targets: for every pixel of the masks' level, the nearest foreground pixel the
// model leaves uncovered (`ids`, the link ids of the pose on the masks' camera), as a label, its
// pixel and the distance to it (pixels of that level).
struct PullFrame {
  cv::Mat label, distance;
  std::vector<cv::Point> at;  // label -> pixel
};
PullFrame pull_frame(const cv::Mat& foreground, const LinkIdBuffer& ids);

}  // namespace kagami
