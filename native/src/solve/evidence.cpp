// What the footage shows: images of the fitted level, background, masks, pull targets.
#include "solve/evidence.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace kagami {

namespace {

void check(const std::atomic<bool>* cancel) {
  if (cancel && cancel->load()) throw Cancelled();
}

// The foreground likelihood of every frame: how far a pixel is from the background, 1 - exp(-(i -
// b)^2 / tau^2), blurred to widen the basin.
std::vector<std::unique_ptr<ImageSampler>> foreground_likelihood(const std::vector<cv::Mat>& level,
                                                                 const SolverSettings& s,
                                                                 const std::atomic<bool>* cancel) {
  std::vector<std::unique_ptr<ImageSampler>> out;
  const cv::Mat background = median_background(level, cancel);
  const float inv_tau2 = static_cast<float>(1.0 / (s.foreground_tau * s.foreground_tau));
  for (const cv::Mat& image : level) {
    check(cancel);
    cv::Mat diff = image - background;
    cv::Mat fg(diff.size(), CV_32F);
    for (int y = 0; y < diff.rows; ++y) {
      for (int x = 0; x < diff.cols; ++x) {
        const float d = diff.at<float>(y, x);
        fg.at<float>(y, x) = 1.0f - std::exp(-d * d * inv_tau2);
      }
    }
    if (s.foreground_blur > 0) {
      cv::Mat blurred;
      cv::GaussianBlur(fg, blurred, cv::Size(), s.foreground_blur);
      fg = blurred;
    }
    out.push_back(std::make_unique<ImageSampler>(fg));
  }
  return out;
}

}  // namespace

cv::Mat median_background(const std::vector<cv::Mat>& frames, const std::atomic<bool>* cancel) {
  const int n = static_cast<int>(frames.size());
  const int samples = std::min(n, 31);
  const int channels = frames[0].channels();
  cv::Mat background(frames[0].size(), frames[0].type());
  std::vector<float> values(samples);
  for (int y = 0; y < background.rows; ++y) {
    check(cancel);
    float* out = background.ptr<float>(y);
    for (int x = 0; x < background.cols * channels; ++x) {
      for (int i = 0; i < samples; ++i) {
        values[i] = frames[samples > 1 ? i * (n - 1) / (samples - 1) : 0].ptr<float>(y)[x];
      }
      std::nth_element(values.begin(), values.begin() + samples / 2, values.end());
      out[x] = values[samples / 2];
    }
  }
  return background;
}

std::vector<cv::Mat> foreground_masks(const Footage& footage, int pyramid, double tau,
                                      const std::atomic<bool>* cancel) {
  const int n = footage.frame_count();
  std::vector<cv::Mat> colour(n);
  for (int i = 0; i < n; ++i) {
    cv::Mat image = footage.colour[i];
    for (int l = footage.colour_level; l < pyramid; ++l) {
      cv::Mat down;
      cv::pyrDown(image, down);
      image = down;
    }
    // Into a new image: `image` may still be the footage's own.
    cv::GaussianBlur(image, colour[i], cv::Size(), 1.0);
  }
  const cv::Mat background = median_background(colour, cancel);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3));
  const float tau2 = static_cast<float>(tau * tau);
  std::vector<cv::Mat> masks(n);
  for (int i = 0; i < n; ++i) {
    check(cancel);
    cv::Mat mask(background.size(), CV_8U);
    for (int y = 0; y < mask.rows; ++y) {
      const cv::Vec3f* c = colour[i].ptr<cv::Vec3f>(y);
      const cv::Vec3f* bg = background.ptr<cv::Vec3f>(y);
      unsigned char* m = mask.ptr<unsigned char>(y);
      for (int x = 0; x < mask.cols; ++x) {
        const cv::Vec3f d = c[x] - bg[x];
        m[x] = d.dot(d) > tau2 ? 255 : 0;
      }
    }
    cv::morphologyEx(mask, masks[i], cv::MORPH_OPEN, kernel);
  }
  return masks;
}

FittedImages fitted_images(const Camera& full, const Footage& footage, int pyramid,
                           const SolverSettings& s, const std::atomic<bool>* cancel) {
  FittedImages out;
  out.camera = pyramid_camera(full, pyramid);
  for (int f = footage.frame_begin; f <= footage.frame_end; ++f) {
    check(cancel);
    cv::Mat img = footage.image(pyramid, f);
    if (s.blur > 0) {
      cv::Mat blurred;
      cv::GaussianBlur(img, blurred, cv::Size(), s.blur);
      img = blurred;
    }
    out.images.push_back(std::make_unique<ImageSampler>(img));
  }
  if (s.silhouette > 0) out.masks = foreground_masks(footage, pyramid, s.silhouette_tau, cancel);
  if (s.foreground > 0) out.foreground = foreground_likelihood(footage.levels[pyramid], s, cancel);
  return out;
}

BackgroundPull background_pull_masks(const Camera& full, const Footage& footage, int level,
                                     const SolverSettings& s, const std::atomic<bool>* cancel) {
  BackgroundPull bp;
  bp.camera = pyramid_camera(full, level);
  bp.foreground = foreground_masks(footage, level, s.silhouette_tau, cancel);
  cv::Mat share = cv::Mat::zeros(bp.foreground[0].size(), CV_32F);
  for (const cv::Mat& m : bp.foreground) cv::accumulate(m / 255, share);
  share /= static_cast<double>(bp.foreground.size());
  bp.trusted = share <= s.background_pull_share;
  return bp;
}

PullFrame pull_frame(const cv::Mat& fg, const LinkIdBuffer& ids) {
  PullFrame pf;
  if (ids.width != fg.cols || ids.height != fg.rows)
    throw std::logic_error("background pull: link ids and masks differ in size");
  cv::Mat src(fg.size(), CV_8U);  // zero at the targets: uncovered foreground
  for (int y = 0; y < fg.rows; ++y) {
    const unsigned char* m = fg.ptr<unsigned char>(y);
    unsigned char* o = src.ptr<unsigned char>(y);
    for (int x = 0; x < fg.cols; ++x)
      o[x] = m[x] && ids.id[static_cast<size_t>(y) * ids.width + x] < 0 ? 0 : 255;
  }
  cv::distanceTransform(src, pf.distance, pf.label, cv::DIST_L2, cv::DIST_MASK_5,
                        cv::DIST_LABEL_PIXEL);
  pf.at.resize(1);
  for (int y = 0; y < src.rows; ++y) {
    const unsigned char* sp = src.ptr<unsigned char>(y);
    const int* lp = pf.label.ptr<int>(y);
    for (int x = 0; x < src.cols; ++x) {
      if (sp[x]) continue;
      if (lp[x] >= static_cast<int>(pf.at.size())) pf.at.resize(lp[x] + 1);
      pf.at[lp[x]] = cv::Point(x, y);
    }
  }
  return pf;
}

}  // namespace kagami
