#pragma once
// CPU edge extraction: grey -> Gaussian -> gradient -> non-maximum thinning -> spreading.
// Orientation is stored modulo pi as an 8-bit code (256 steps over 180 degrees) because the
// paper's edge correlation Phi is insensitive to gradient sign.
#include <opencv2/core.hpp>

namespace blort {

/// Parameters of the edge chain (paper §4.1: "edge image I^e"), units in pixels / grey in [0,1].
struct EdgeParams {
  double gaussian_sigma = 1.0;  ///< smoothing before the gradient (px)
  float min_gradient = 0.03f;   ///< gradient magnitude (grey units / px) for an edge pixel
  int spread_levels = 4;        ///< K: camera edges are spread over K px with decaying strength
  float spread_decay = 0.75f;   ///< strength factor per px of distance from the thin edge
  /// Coarse-to-fine: the first particle iteration sees edges spread over coarse_spread_levels px
  /// with coarse_spread_decay, later iterations interpolate down to (spread_levels,
  /// spread_decay). Wide spreading gives the likelihood a slope far from the edges, so large
  /// inter-frame motion is still found; narrow spreading gives precision. 0 = off.
  int coarse_spread_levels = 10;
  float coarse_spread_decay = 0.88f;
  /// Locate thin edges to sub-pixel precision (parabola through the gradient magnitude across
  /// the edge) and measure spreading distances to the edge line, not to the pixel centre.
  /// Without it every edge sits on a pixel centre, so a pose whose model edges also land on
  /// pixel centres (the representative pose they were extracted at) scores up to ~10% higher
  /// than an equally good pose between pixels: a bias that makes the tracker stick.
  bool subpixel = true;
};

/// Distance code of EdgeImage::distance: quarter pixels, 255 = no edge within reach.
constexpr float kDistanceUnitsPerPixel = 4.0f;

/// Thin or spread edge image over a region of interest.
struct EdgeImage {
  cv::Rect roi;         ///< where in the full image these pixels lie
  cv::Mat orientation;  ///< CV_8U: gradient orientation mod pi, code = round(theta/pi*256)&255
  cv::Mat strength;     ///< CV_8U: 0 = no edge, 255 = on a thin edge; decays with spreading
  cv::Mat distance;     ///< CV_8U distance to the nearest thin edge (kDistanceUnitsPerPixel
                        ///< per px, 255 beyond reach); filled by spreadEdges
  cv::Mat offset;       ///< CV_32FC2 sub-pixel position of each thin edge pixel relative to
                        ///< its centre (zeros without EdgeParams::subpixel); filled by thinEdges
  cv::Mat normal;       ///< CV_32FC2 unit gradient of each thin edge pixel; filled by thinEdges
};

/// Orientation code (mod pi, 256 steps) of a gradient vector (gx, gy); 0 for (0, 0).
/// Inline and branch-light with a polynomial arctangent (max error 1.2e-5 rad, under 1/1000 of a
/// code step): it runs per edge pixel and per projected model edge of every particle, where
/// std::atan2 was 15% of a complex model's frame time.
inline uint8_t orientationCode(float gx, float gy) {
  const float ax = gx < 0 ? -gx : gx, ay = gy < 0 ? -gy : gy;
  const float big = ax > ay ? ax : ay, small = ax > ay ? ay : ax;
  const float a = big > 0 ? small / big : 0.0f;  // in [0, 1]
  const float s = a * a;
  // atan(a) on [0, 1], odd polynomial of degree 9 (iteratively reweighted least-squares fit).
  float theta =
      a * (0.999866329f +
           s * (-0.330304774f + s * (0.180159244f + s * (-0.085156270f + s * 0.020845073f))));
  constexpr float kPi = 3.14159265358979f;
  if (ay > ax) theta = 0.5f * kPi - theta;
  if (gx < 0) theta = kPi - theta;
  if (gy < 0) theta = kPi - theta;  // orientation mod pi: (gx, -|gy|) ~ (-gx, |gy|)
  const int code = static_cast<int>(theta * (256.0f / kPi) + 0.5f);
  return static_cast<uint8_t>(code & 255);
}

/// Converts BGR/grey 8-bit or float to CV_32F grey in [0,1].
cv::Mat toGreyFloat(const cv::Mat& image);

/// Thin (non-maximum suppressed) edges of `grey` (CV_32F, [0,1]) inside roi.
/// `mask` (optional, CV_8U, same size as grey) restricts edges to non-zero mask pixels.
EdgeImage thinEdges(const cv::Mat& grey, cv::Rect roi, const EdgeParams& params,
                    const cv::Mat& mask = cv::Mat());

/// Exact Euclidean nearest-seed transform limited to max_distance px: for each pixel of
/// `seeds` (CV_8U, non-zero = seed) the position (x, y) of its nearest seed into `nearest`
/// (CV_32SC2, (-1, -1) when none lies within max_distance) and the squared distance into
/// `squared` (CV_32S). Two separable passes (nearest seed up and down each column, then the
/// best of the columns within reach along each row), both branch-free so they vectorise:
/// about 3x cheaper than cv::distanceTransform with labels here, which also only approximates
/// with a 5x5 chamfer mask. Ties go to either seed.
void nearestSeeds(const cv::Mat& seeds, float max_distance, cv::Mat& nearest, cv::Mat& squared);

/// Spreads thin edges over params.spread_levels pixels: each pixel takes the orientation of the
/// nearest thin edge pixel and strength 255 * decay^distance (0 beyond K). Orientation and
/// `distance` reach max(spread_levels, coarse_spread_levels) px.
EdgeImage spreadEdges(const EdgeImage& thin, const EdgeParams& params);

/// Canny edges whose hysteresis thresholds adjust to the image ("Taking in Shape" §3 uses
/// Deriche with self-adjusting thresholds): Gaussian blur_sigma, Sobel, high threshold = the
/// high_quantile of the L2 gradient magnitudes (at least min_high), low = low_ratio * high.
struct AdaptiveCanny {
  cv::Mat edges;                                 ///< CV_8U, 255 on edgels
  double high_threshold = 0, low_threshold = 0;  ///< chosen for this image (Sobel L2 units)
};
/// image: CV_8UC1 grey, or CV_8UC3 BGR (per pixel the gradient of the channel with the
/// largest magnitude, as cv::Canny does for colour); throws blort::Error otherwise.
AdaptiveCanny adaptiveCanny(const cv::Mat& image, double blur_sigma, double high_quantile,
                            double low_ratio, double min_high);

/// adaptiveCanny on the grey image, supplemented by colour where the grey gradient is weak:
/// per pixel, the strongest BGR channel's gradient times colour_weight (> 0) replaces the grey
/// gradient where it is larger. The thresholds are those of the grey gradients, so an edge
/// of the same luminance on both sides (a grey side before a green ground) shows, while print
/// whose edges already have a luminance step adds no lines. Throws blort::Error unless bgr is
/// CV_8UC3.
AdaptiveCanny adaptiveCannyColourSupplemented(const cv::Mat& bgr, double blur_sigma,
                                              double high_quantile, double low_ratio,
                                              double min_high, double colour_weight);

/// Phi of the paper as 8-bit lookup: 1 - 2*delta/pi with delta the orientation difference
/// folded into [0, pi/2]; index by (code_a - code_b) & 255.
const float* edgeCorrelationTable();

}  // namespace blort
