#include "blort/imgproc/edges.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "blort/core/error.h"

namespace blort {

cv::Mat toGreyFloat(const cv::Mat& image) {
  if (image.empty()) throw Error("empty image");
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  else if (image.channels() == 1)
    grey = image;
  else
    throw Error("unsupported image with " + std::to_string(image.channels()) + " channels");
  cv::Mat out;
  const double scale = grey.depth() == CV_8U    ? 1.0 / 255.0
                       : grey.depth() == CV_16U ? 1.0 / 65535.0
                                                : 1.0;
  grey.convertTo(out, CV_32F, scale);
  return out;
}

EdgeImage thinEdges(const cv::Mat& grey, cv::Rect roi, const EdgeParams& params,
                    const cv::Mat& mask) {
  if (grey.type() != CV_32F) throw Error("thinEdges: expected CV_32F grey image");
  roi &= cv::Rect(0, 0, grey.cols, grey.rows);
  EdgeImage out;
  out.roi = roi;
  out.orientation = cv::Mat::zeros(roi.size(), CV_8U);
  out.strength = cv::Mat::zeros(roi.size(), CV_8U);
  out.offset = cv::Mat::zeros(roi.size(), CV_32FC2);
  out.normal = cv::Mat::zeros(roi.size(), CV_32FC2);
  if (roi.width < 3 || roi.height < 3) return out;

  // Work on the roi plus a border so the Gaussian and Sobel see real neighbours.
  const int border = static_cast<int>(std::ceil(3 * params.gaussian_sigma)) + 2;
  const cv::Rect padded = (roi + cv::Size(2 * border, 2 * border) - cv::Point(border, border)) &
                          cv::Rect(0, 0, grey.cols, grey.rows);
  cv::Mat smooth, gx, gy;
  if (params.gaussian_sigma > 0)
    cv::GaussianBlur(grey(padded), smooth, cv::Size(), params.gaussian_sigma);
  else
    smooth = grey(padded);
  cv::Sobel(smooth, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(smooth, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
  cv::Mat magnitude;
  cv::magnitude(gx, gy, magnitude);

  const cv::Point offset = roi.tl() - padded.tl();
  const float t = params.min_gradient;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < roi.height; ++y) {
    const int py = y + offset.y;
    if (py < 1 || py >= padded.height - 1) continue;
    const float* m0 = magnitude.ptr<float>(py - 1);
    const float* m1 = magnitude.ptr<float>(py);
    const float* m2 = magnitude.ptr<float>(py + 1);
    const float* rx = gx.ptr<float>(py);
    const float* ry = gy.ptr<float>(py);
    const uint8_t* mrow = mask.empty() ? nullptr : mask.ptr<uint8_t>(roi.y + y);
    uint8_t* orow = out.orientation.ptr<uint8_t>(y);
    uint8_t* srow = out.strength.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      const int px = x + offset.x;
      if (px < 1 || px >= padded.width - 1) continue;
      const float m = m1[px];
      if (m < t || (mrow && !mrow[roi.x + x])) continue;
      // Non-maximum suppression across the edge, gradient direction quantised to 4 sectors.
      const float ax = std::abs(rx[px]), ay = std::abs(ry[px]);
      float n1, n2;
      cv::Point2f step;  // from the n1 neighbour towards the n2 neighbour
      if (ay <= 0.4142f * ax) {
        n1 = m1[px - 1];
        n2 = m1[px + 1];
        step = {1, 0};
      } else if (ax <= 0.4142f * ay) {
        n1 = m0[px];
        n2 = m2[px];
        step = {0, 1};
      } else if ((rx[px] > 0) == (ry[px] > 0)) {
        n1 = m0[px - 1];
        n2 = m2[px + 1];
        step = {1, 1};
      } else {
        n1 = m0[px + 1];
        n2 = m2[px - 1];
        step = {-1, 1};
      }
      // >= on one side and > on the other keeps exactly one pixel of a plateau.
      if (m < n1 || m <= n2) continue;
      orow[x] = orientationCode(rx[px], ry[px]);
      srow[x] = 255;
      out.normal.at<cv::Vec2f>(y, x) = cv::Vec2f(rx[px] / m, ry[px] / m);
      if (params.subpixel) {
        // Vertex of the parabola through (-1, n1), (0, m), (1, n2), within half a step.
        const float curvature = n1 - 2 * m + n2;
        const float t =
            curvature < 0 ? std::clamp(0.5f * (n1 - n2) / curvature, -0.5f, 0.5f) : 0.0f;
        out.offset.at<cv::Vec2f>(y, x) = cv::Vec2f(t * step.x, t * step.y);
      }
    }
  }
  return out;
}

void nearestSeeds(const cv::Mat& seeds, float max_distance, cv::Mat& nearest, cv::Mat& squared) {
  if (seeds.type() != CV_8U) throw Error("nearestSeeds: seeds must be CV_8U");
  const int rows = seeds.rows, cols = seeds.cols;
  nearest.create(seeds.size(), CV_32SC2);
  squared.create(seeds.size(), CV_32S);
  nearest.setTo(cv::Scalar::all(-1));
  squared.setTo(std::numeric_limits<int>::max());
  if (seeds.empty() || !(max_distance >= 0)) return;
  // Beyond 16000 px nothing changes for any image, and the squares stay far from overflow.
  const float limit = std::min(max_distance, 16000.0f);
  const int reach = static_cast<int>(std::floor(limit));
  const int max_squared = static_cast<int>(std::floor(double(limit) * limit));
  // "Far": larger than any squared distance within reach, small enough that far + reach^2
  // and the sweeps' sentinels do not overflow.
  constexpr int kFar = std::numeric_limits<int>::max() / 4;
  constexpr int kColumnBlock = 64;  // columns per pass-1 work item (a few cache lines per row)
  // Pass 1: per column, the nearest seed row above and below, by one sweep down and one up over
  // the rows (a block of columns at a time). Every loop here and in pass 2 is branch-free over
  // contiguous memory, so it vectorises; the bounded reach makes the brute-force row pass cheaper
  // than an exact lower-envelope one.
  cv::Mat seed_row(seeds.size(), CV_32S), column_squared(seeds.size(), CV_32S);
  // Both passes split over the cores (pass 1 by column blocks, pass 2 by rows) in one parallel
  // region, as the spreading is the largest stage of frame processing (with the final spread
  // loop, 1.0 -> 0.8 ms for the bench box's 282x245 ROI on 2 cores).
#pragma omp parallel
  {
#pragma omp for schedule(static)
    for (int block = 0; block < cols; block += kColumnBlock) {
      const int end = std::min(cols, block + kColumnBlock);
      int last[kColumnBlock];
      std::fill(last, last + (end - block), -kFar);
      for (int y = 0; y < rows; ++y) {
        const uint8_t* in = seeds.ptr<uint8_t>(y);
        int* row_of = seed_row.ptr<int>(y);
        for (int x = block; x < end; ++x) {
          last[x - block] = in[x] ? y : last[x - block];
          row_of[x] = last[x - block];
        }
      }
      std::fill(last, last + (end - block), 2 * kFar);
      for (int y = rows - 1; y >= 0; --y) {
        const uint8_t* in = seeds.ptr<uint8_t>(y);
        int* row_of = seed_row.ptr<int>(y);
        int* dy2 = column_squared.ptr<int>(y);
        for (int x = block; x < end; ++x) {
          int& below = last[x - block];
          below = in[x] ? y : below;
          const int up = y - row_of[x], down = below - y;
          const int dy = std::min(up, down);
          row_of[x] = down < up ? below : row_of[x];
          dy2[x] = dy <= reach ? dy * dy : kFar;
        }
      }
    }
    // Pass 2: per row, the best of the columns within reach: (x - q)^2 + dy2(q).
    std::vector<int> padded(static_cast<size_t>(cols + 2 * reach), kFar);
    std::vector<int> best(cols), best_q(cols);
#pragma omp for schedule(static)
    for (int y = 0; y < rows; ++y) {
      const int* dy2 = column_squared.ptr<int>(y);
      std::copy(dy2, dy2 + cols, padded.begin() + reach);
      std::fill(best.begin(), best.end(), kFar);
      for (int dx = -reach; dx <= reach; ++dx) {
        const int* shifted = padded.data() + reach + dx;
        const int dx2 = dx * dx;
        for (int x = 0; x < cols; ++x) {
          const int candidate = shifted[x] + dx2;
          const bool better = candidate < best[x];
          best[x] = better ? candidate : best[x];
          best_q[x] = better ? x + dx : best_q[x];
        }
      }
      const int* row_of = seed_row.ptr<int>(y);
      cv::Vec2i* out_seed = nearest.ptr<cv::Vec2i>(y);
      int* out_squared = squared.ptr<int>(y);
      for (int x = 0; x < cols; ++x) {
        if (best[x] > max_squared) continue;
        out_seed[x] = cv::Vec2i(best_q[x], row_of[best_q[x]]);
        out_squared[x] = best[x];
      }
    }
  }
}

EdgeImage spreadEdges(const EdgeImage& thin, const EdgeParams& params) {
  EdgeImage out;
  out.roi = thin.roi;
  out.orientation = thin.orientation.clone();
  out.strength = thin.strength.clone();
  out.distance = cv::Mat(thin.strength.size(), CV_8U, cv::Scalar(255));
  out.distance.setTo(0, thin.strength);
  const int K = params.spread_levels;
  const int reach = std::max(K, params.coarse_spread_levels);
  if (reach <= 0 || thin.strength.empty()) return out;
  // The nearest thin edge pixel gives both the decayed strength and the orientation to
  // inherit, in one pass (cheaper than K dilations on the CPU, and 3-4x cheaper than
  // cv::distanceTransform with labels, which also only approximates with a 5x5 mask).
  cv::Mat nearest, squared;
  nearestSeeds(thin.strength, reach + 0.5f, nearest, squared);
  struct EdgePixel {
    uint8_t orientation;
    cv::Point2f position;  // sub-pixel, ROI coordinates
    cv::Vec2f normal;
  };
  const bool subpixel = params.subpixel && !thin.offset.empty() && !thin.normal.empty();
  auto edgePixel = [&](const cv::Vec2i& seed) {
    const int ex = seed[0], ey = seed[1];
    EdgePixel e{thin.orientation.at<uint8_t>(ey, ex),
                cv::Point2f(static_cast<float>(ex), static_cast<float>(ey)), cv::Vec2f(0, 0)};
    if (subpixel) {
      const cv::Vec2f off = thin.offset.at<cv::Vec2f>(ey, ex);
      e.position += cv::Point2f(off[0], off[1]);
      e.normal = thin.normal.at<cv::Vec2f>(ey, ex);
    }
    return e;
  };
  // Distance from a pixel centre to the edge through its nearest edge pixel: across the edge
  // line, plus whatever lies beyond half a pixel along it (edge ends, corners).
  auto edgeDistance = [&](int x, int y, const EdgePixel& e) {
    const float dx = x - e.position.x, dy = y - e.position.y;
    const float across = dx * e.normal[0] + dy * e.normal[1];
    const float along = std::max(0.0f, std::abs(-dx * e.normal[1] + dy * e.normal[0]) - 0.5f);
    return std::sqrt(across * across + along * along);
  };
  // Strength of the decayed spreading, tabulated at 1/64 px: within half a level of
  // 255 * decay^d, without a pow() per pixel (~7% of a 2x50 tracking frame otherwise).
  constexpr float kStrengthSteps = 64.0f;
  std::vector<uint8_t> strength_lut(static_cast<size_t>((K + 0.5f) * kStrengthSteps) + 2);
  for (size_t i = 0; i < strength_lut.size(); ++i)
    strength_lut[i] = static_cast<uint8_t>(std::lround(
        255.0 * std::pow(static_cast<double>(params.spread_decay), i / kStrengthSteps)));
#pragma omp parallel for schedule(static)
  for (int y = 0; y < nearest.rows; ++y) {
    const cv::Vec2i* seed = nearest.ptr<cv::Vec2i>(y);
    const int* sq = squared.ptr<int>(y);
    uint8_t* o = out.orientation.ptr<uint8_t>(y);
    uint8_t* s = out.strength.ptr<uint8_t>(y);
    uint8_t* dcode = out.distance.ptr<uint8_t>(y);
    for (int x = 0; x < nearest.cols; ++x) {
      if (seed[x][0] < 0) continue;
      const EdgePixel e = edgePixel(seed[x]);
      // Without sub-pixel positions the distance is the centre-to-centre one (0 on the edge).
      const float d = subpixel ? edgeDistance(x, y, e)
                      : s[x]   ? 0.0f
                               : std::sqrt(static_cast<float>(sq[x]));
      o[x] = e.orientation;
      // d >= 0, so adding 0.5 and truncating rounds like std::round.
      dcode[x] = static_cast<uint8_t>(std::min(254.0f, d * kDistanceUnitsPerPixel + 0.5f));
      // Strength from the 1/64-px distance, not the quarter-pixel code: a smooth fall-off lets
      // particles resolve sub-pixel shifts.
      if (d <= K + 0.5f) s[x] = strength_lut[static_cast<size_t>(d * kStrengthSteps + 0.5f)];
    }
  }
  return out;
}

const float* edgeCorrelationTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int d = 0; d < 256; ++d) {
      const int folded = std::min(d, 256 - d);  // 0..128 = 0..pi/2
      t[d] = 1.0f - folded / 128.0f;
    }
    return t;
  }();
  return table.data();
}

namespace {

/// Per pixel, the gradient of the channel with the largest magnitude (Sobel, CV_16S): a grey
/// side in front of a green ground of the same luminance still shows its outline.
void strongestChannelGradient(const cv::Mat& smooth, cv::Mat& dx, cv::Mat& dy) {
  cv::Mat gx, gy;
  cv::Sobel(smooth, gx, CV_16S, 1, 0, 3);
  cv::Sobel(smooth, gy, CV_16S, 0, 1, 3);
  const int channels = smooth.channels();
  if (channels == 1) {
    dx = gx;
    dy = gy;
    return;
  }
  dx.create(smooth.size(), CV_16SC1);
  dy.create(smooth.size(), CV_16SC1);
  for (int y = 0; y < smooth.rows; ++y) {
    const int16_t* px = gx.ptr<int16_t>(y);
    const int16_t* py = gy.ptr<int16_t>(y);
    int16_t* ox = dx.ptr<int16_t>(y);
    int16_t* oy = dy.ptr<int16_t>(y);
    for (int x = 0; x < smooth.cols; ++x) {
      int best = 0, best_m = -1;
      for (int c = 0; c < channels; ++c) {
        const int i = x * channels + c;
        const int m = int(px[i]) * px[i] + int(py[i]) * py[i];
        if (m > best_m) best_m = m, best = i;
      }
      ox[x] = px[best];
      oy[x] = py[best];
    }
  }
}

/// Sobel magnitude histogram (bins of 1, the last one open) of (dx, dy).
std::vector<int> magnitudeHistogram(const cv::Mat& dx, const cv::Mat& dy) {
  std::vector<int> hist(2048, 0);
  for (int y = 0; y < dx.rows; ++y) {
    const int16_t* px = dx.ptr<int16_t>(y);
    const int16_t* py = dy.ptr<int16_t>(y);
    for (int x = 0; x < dx.cols; ++x) {
      const int m = int(std::sqrt(double(px[x]) * px[x] + double(py[x]) * py[x]));
      ++hist[std::min(m, 2047)];
    }
  }
  return hist;
}

/// Canny on (dx, dy) with the high threshold at the high_quantile of `hist` (at least min_high).
AdaptiveCanny cannyAtQuantile(const cv::Mat& dx, const cv::Mat& dy, const std::vector<int>& hist,
                              double high_quantile, double low_ratio, double min_high) {
  const double target = high_quantile * double(dx.total());
  double acc = 0;
  int q = 0;
  while (q < 2047 && acc + hist[size_t(q)] < target) acc += hist[size_t(q++)];
  AdaptiveCanny out;
  out.high_threshold = std::max(min_high, double(q));
  out.low_threshold = low_ratio * out.high_threshold;
  cv::Canny(dx, dy, out.edges, out.low_threshold, out.high_threshold, true);
  return out;
}

}  // namespace

AdaptiveCanny adaptiveCannyColourSupplemented(const cv::Mat& bgr, double blur_sigma,
                                              double high_quantile, double low_ratio,
                                              double min_high, double colour_weight) {
  if (bgr.empty() || bgr.type() != CV_8UC3)
    throw Error("adaptiveCannyColourSupplemented: image must be 8-bit BGR");
  if (!(colour_weight > 0)) throw Error("adaptiveCannyColourSupplemented: colour_weight <= 0");
  cv::Mat grey, smooth_grey, smooth_bgr, dx, dy, cdx, cdy;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::GaussianBlur(grey, smooth_grey, cv::Size(), blur_sigma);
  cv::GaussianBlur(bgr, smooth_bgr, cv::Size(), blur_sigma);
  strongestChannelGradient(smooth_grey, dx, dy);
  // The thresholds come from the grey gradients alone, so they do not move with the print.
  const std::vector<int> hist = magnitudeHistogram(dx, dy);
  strongestChannelGradient(smooth_bgr, cdx, cdy);
  const double w2 = colour_weight * colour_weight;
  for (int y = 0; y < bgr.rows; ++y) {
    int16_t* gx = dx.ptr<int16_t>(y);
    int16_t* gy = dy.ptr<int16_t>(y);
    const int16_t* cx = cdx.ptr<int16_t>(y);
    const int16_t* cy = cdy.ptr<int16_t>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      const double g = double(gx[x]) * gx[x] + double(gy[x]) * gy[x];
      const double c = double(cx[x]) * cx[x] + double(cy[x]) * cy[x];
      if (w2 * c > g) {
        gx[x] = int16_t(std::lround(colour_weight * cx[x]));
        gy[x] = int16_t(std::lround(colour_weight * cy[x]));
      }
    }
  }
  return cannyAtQuantile(dx, dy, hist, high_quantile, low_ratio, min_high);
}

AdaptiveCanny adaptiveCanny(const cv::Mat& image, double blur_sigma, double high_quantile,
                            double low_ratio, double min_high) {
  if (image.empty()) throw Error("adaptiveCanny: empty image");
  if (image.type() != CV_8UC1 && image.type() != CV_8UC3)
    throw Error("adaptiveCanny: image must be 8-bit grey or BGR");
  cv::Mat smooth, dx, dy;
  cv::GaussianBlur(image, smooth, cv::Size(), blur_sigma);
  strongestChannelGradient(smooth, dx, dy);
  // The high threshold follows the magnitude histogram, so contrast and texture set it.
  return cannyAtQuantile(dx, dy, magnitudeHistogram(dx, dy), high_quantile, low_ratio, min_high);
}

}  // namespace blort
