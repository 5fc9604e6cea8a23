#include "blort/recognizer/features.h"

#include <cmath>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/imgproc/edges.h"

namespace blort {

namespace {

/// Linear grey-level stretch mapping the `fraction` and 1 - `fraction` quantiles to 0 and 255.
cv::Mat stretchContrast(const cv::Mat& grey, const cv::Mat& mask, double fraction) {
  int hist[256] = {0};
  int total = 0;
  for (int y = 0; y < grey.rows; ++y) {
    const uchar* g = grey.ptr<uchar>(y);
    const uchar* m = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    for (int x = 0; x < grey.cols; ++x)
      if (!m || m[x]) ++hist[g[x]], ++total;
  }
  if (total == 0) return grey;
  const int cut = static_cast<int>(fraction * total);
  int lo = 0, hi = 255, acc = 0;
  while (lo < 255 && acc + hist[lo] <= cut) acc += hist[lo++];
  acc = 0;
  while (hi > 0 && acc + hist[hi] <= cut) acc += hist[hi--];
  if (hi - lo < 8) return grey;  // (nearly) uniform: nothing to stretch
  cv::Mat out;
  grey.convertTo(out, CV_8U, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
  return out;
}

}  // namespace

void FeatureConfig::validate() const {
  if (!(stretch_fraction >= 0 && stretch_fraction < 0.5))
    throw Error("features_stretch_fraction must be in [0, 0.5)");
  if (max_features < 0) throw Error("features_max_features must be >= 0");
  if (octave_layers < 1 || octave_layers > 8) throw Error("features_octave_layers must be in 1..8");
  if (!(contrast_threshold > 0) || !std::isfinite(contrast_threshold))
    throw Error("features_contrast_threshold must be > 0");
  if (!(edge_threshold > 1) || !std::isfinite(edge_threshold))
    throw Error("features_edge_threshold must be > 1");
  if (!(sigma > 0) || !std::isfinite(sigma)) throw Error("features_sigma must be > 0");
}

ImageFeatures detectFeatures(const cv::Mat& image, const FeatureConfig& config,
                             const cv::Mat& mask) {
  if (image.empty()) throw Error("detectFeatures: empty image");
  if (!mask.empty() && (mask.size() != image.size() || mask.type() != CV_8U))
    throw Error("detectFeatures: mask must be CV_8U of the image size");
  config.validate();
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 1)
    grey = image;
  else
    throw Error("detectFeatures: image must be grey or BGR");
  if (grey.depth() != CV_8U) throw Error("detectFeatures: image must be 8-bit");
  if (config.stretch_fraction > 0) grey = stretchContrast(grey, mask, config.stretch_fraction);
  // A fresh detector per call keeps this function thread-safe (recognition may run in a worker).
  cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(config.max_features, config.octave_layers, config.contrast_threshold,
                       config.edge_threshold, config.sigma);
  ImageFeatures features;
  sift->detectAndCompute(grey, mask, features.keypoints, features.descriptors);
  if (features.descriptors.empty()) {
    features.descriptors.create(0, 128, CV_32F);
    features.keypoints.clear();
    return features;
  }
  features.descriptors.convertTo(features.descriptors, CV_32F);
  for (int r = 0; r < features.descriptors.rows; ++r) {
    cv::Mat row = features.descriptors.row(r);
    const double n = cv::norm(row);
    if (n > 0) row *= 1.0 / n;
  }
  return features;
}

cv::Mat orientedEdgels(const cv::Mat& image) {
  if (image.empty()) throw Error("orientedEdgels: empty image");
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = image;
  if (grey.type() != CV_8U) throw Error("orientedEdgels: image must be 8-bit grey or BGR");
  const cv::Mat edgels = adaptiveCanny(grey, 1.0, 0.85, 0.4, 8.0).edges;
  // The same smoothing and Sobel as adaptiveCanny, for the edgels' gradient orientations.
  cv::Mat smooth, dx, dy;
  cv::GaussianBlur(grey, smooth, cv::Size(), 1.0);
  cv::Sobel(smooth, dx, CV_32F, 1, 0, 3);
  cv::Sobel(smooth, dy, CV_32F, 0, 1, 3);
  cv::Mat bits = cv::Mat::zeros(grey.size(), CV_8U);
  for (int y = 0; y < grey.rows; ++y) {
    const uchar* e = edgels.ptr<uchar>(y);
    uchar* b = bits.ptr<uchar>(y);
    for (int x = 0; x < grey.cols; ++x)
      if (e[x]) b[x] = uchar(1u << orientationBin(dx.at<float>(y, x), dy.at<float>(y, x)));
  }
  return bits;
}

cv::Mat spreadEdgels(const cv::Mat& edgels) {
  if (edgels.type() != CV_8U) throw Error("spreadEdgels: edgels must be CV_8U");
  // Dilating the bit image spreads every bit at once: dilation of CV_8U takes the maximum,
  // not the bitwise or, so each bin is dilated on its own.
  const cv::Mat spread = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5));
  cv::Mat map = cv::Mat::zeros(edgels.size(), CV_8U), bin, grown;
  for (int b = 0; b < kEdgeOrientationBins; ++b) {
    cv::bitwise_and(edgels, cv::Scalar(1 << b), bin);
    cv::dilate(bin, grown, spread);
    map |= grown;
  }
  return map;
}

cv::Mat edgeMap(const cv::Mat& image) { return spreadEdgels(orientedEdgels(image)); }

int orientationBin(float gx, float gy) {
  double theta = std::atan2(gy, gx);  // (-pi, pi]; orientation is taken mod pi
  if (theta < 0) theta += M_PI;
  const int bin = static_cast<int>(theta * (kEdgeOrientationBins / M_PI));
  return std::min(bin, kEdgeOrientationBins - 1);
}

double laplacianVariance(const cv::Mat& image, cv::Rect roi) {
  if (image.empty()) throw Error("laplacianVariance: empty image");
  roi &= cv::Rect(0, 0, image.cols, image.rows);
  if (roi.area() < 9) return 0;
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image(roi), grey, cv::COLOR_BGR2GRAY);
  else
    grey = image(roi);
  cv::Mat lap;
  cv::Laplacian(grey, lap, CV_32F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lap, mean, stddev);
  return stddev[0] * stddev[0];
}

}  // namespace blort
