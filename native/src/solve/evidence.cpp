// What the footage shows: images of the fitted level, background, masks, pull targets.
#include "solve/evidence.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace kagami {

namespace {

void check(const std::atomic<bool>* cancel) {
  if (cancel && cancel->load()) throw Cancelled();
}

// The frames median_background samples of a range of n: up to 31, spread evenly.
std::vector<int> median_samples(const Footage& footage) {
  const int n = footage.frame_count();
  const int samples = std::min(n, 31);
  std::vector<int> frames;
  for (int i = 0; i < samples; ++i)
    frames.push_back(footage.frame_begin + (samples > 1 ? i * (n - 1) / (samples - 1) : 0));
  return frames;
}

// The median background of the range's images made by `image` (one pass over the sampled frames,
// holding only them).
cv::Mat footage_background(const Footage& footage,
                           const std::function<cv::Mat(const FootageImage&)>& image,
                           const std::atomic<bool>* cancel) {
  std::vector<cv::Mat> sampled;
  footage.each(median_samples(footage),
               [&](int, const FootageImage& im) { sampled.push_back(image(im)); });
  return median_background(sampled, cancel);
}

// The foreground likelihood of every frame: how far a pixel is from the background, 1 - exp(-(i -
// b)^2 / tau^2), blurred to widen the basin.
std::vector<std::unique_ptr<ImageSampler>> foreground_likelihood(const Footage& footage,
                                                                 int pyramid,
                                                                 const SolverSettings& s,
                                                                 const std::atomic<bool>* cancel) {
  std::vector<std::unique_ptr<ImageSampler>> out;
  auto grey = [&](const FootageImage& im) { return Footage::grey_at(im, pyramid); };
  const cv::Mat background = footage_background(footage, grey, cancel);
  const float inv_tau2 = static_cast<float>(1.0 / (s.foreground_tau * s.foreground_tau));
  footage.each([&](int, const FootageImage& im) {
    check(cancel);
    cv::Mat diff = grey(im) - background;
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
  });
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
  // Each frame's colour at the level, lightly blurred: made twice for the sampled frames (once
  // for the background, once for the mask) so that only the samples are held at a time.
  auto colour = [&](const FootageImage& im) {
    cv::Mat blurred;
    cv::GaussianBlur(footage.colour_at(im, pyramid), blurred, cv::Size(), 1.0);
    return blurred;
  };
  const cv::Mat background = footage_background(footage, colour, cancel);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3));
  const float tau2 = static_cast<float>(tau * tau);
  std::vector<cv::Mat> masks;
  footage.each([&](int, const FootageImage& im) {
    check(cancel);
    const cv::Mat c_image = colour(im);
    cv::Mat mask(background.size(), CV_8U);
    for (int y = 0; y < mask.rows; ++y) {
      const cv::Vec3f* c = c_image.ptr<cv::Vec3f>(y);
      const cv::Vec3f* bg = background.ptr<cv::Vec3f>(y);
      unsigned char* m = mask.ptr<unsigned char>(y);
      for (int x = 0; x < mask.cols; ++x) {
        const cv::Vec3f d = c[x] - bg[x];
        m[x] = d.dot(d) > tau2 ? 255 : 0;
      }
    }
    masks.emplace_back();
    cv::morphologyEx(mask, masks.back(), cv::MORPH_OPEN, kernel);
  });
  return masks;
}

FittedImages fitted_images(const Camera& full, const Footage& footage, int pyramid,
                           const SolverSettings& s, const std::atomic<bool>* cancel) {
  FittedImages out;
  out.camera = pyramid_camera(full, pyramid);
  footage.each([&](int, const FootageImage& im) {
    check(cancel);
    cv::Mat img = Footage::grey_at(im, pyramid);
    if (s.blur > 0) {
      cv::Mat blurred;
      cv::GaussianBlur(img, blurred, cv::Size(), s.blur);
      img = blurred;
    }
    out.images.push_back(std::make_unique<ImageSampler>(img));
  });
  if (s.silhouette > 0) out.masks = foreground_masks(footage, pyramid, s.silhouette_tau, cancel);
  if (s.foreground > 0) out.foreground = foreground_likelihood(footage, pyramid, s, cancel);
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
