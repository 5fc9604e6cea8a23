#pragma once
// Lowest level of the shape detector: edges with self-adjusting hysteresis thresholds, edgel
// chains, and their segmentation into straight line segments and convex arcs.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace blort::detector {

/// A straight edge segment (pixels, sub-pixel end points from a total-least-squares fit).
struct LineSegment {
  Eigen::Vector2d a, b;  ///< end 0 and end 1
  double length() const { return (b - a).norm(); }
  /// Unit direction from end 0 to end 1.
  Eigen::Vector2d direction() const { return (b - a).normalized(); }
  /// End point 0 or 1.
  const Eigen::Vector2d& end(int e) const { return e ? b : a; }
  /// Unit direction pointing out of the segment at end e.
  Eigen::Vector2d outward(int e) const { return e ? direction() : Eigen::Vector2d(-direction()); }
};

/// A convex piece of an edgel chain whose direction turns steadily one way (part of an ellipse).
struct Arc {
  std::vector<Eigen::Vector2d> points;  ///< edgels in chain order (pixels)
  Eigen::Vector2d tangent0, tangent1;   ///< unit directions pointing out of the arc at each end
  double turning_rad = 0;               ///< total absolute turning angle along the arc
  int turn_sign = 0;                    ///< +1 / -1: sense of rotation in image coordinates
  const Eigen::Vector2d& end(int e) const { return e ? points.back() : points.front(); }
  const Eigen::Vector2d& outward(int e) const { return e ? tangent1 : tangent0; }
};

/// Edge detection and segmentation parameters (pixels unless stated).
struct PrimitiveOptions {
  double blur_sigma = 1.0;  ///< Gaussian pre-smoothing before the gradient
  /// Gradients of colour images per channel, the strongest one per pixel (not in the paper,
  /// which works on grey): an object whose side has the ground's luminance but not its colour
  /// keeps its outline. Off by default: on the playground benchmark at 400 ms it found more
  /// three-face cuboids (60 -> 79) but colourful print gave 3x the lines on textured boxes
  /// and the search ran out of time there (331 TP / 39 FP -> 322 / 57). Grey images are
  /// unaffected.
  bool colour_edges = false;
  /// Grey edges supplemented by colour (adaptiveCannyColourSupplemented; not in the paper):
  /// where the strongest BGR channel's gradient times this weight exceeds the grey gradient, it
  /// is used instead; the thresholds stay those of the grey image, so print with a luminance
  /// step adds no lines (what sank colour_edges) while a side of the ground's luminance but
  /// not its colour keeps its outline. Playground at 400 ms: 389 / 14 -> 407 / 12 (0.25 /
  /// 0.35 / 0.5 / 0.7: 398 / 11, 401 / 10, 400 / 12, 392 / 16); its scenes 37-73, 380 / 17
  /// -> 387 / 20; one-colour plain objects 355 / 15 -> 398 / 11. 0 = off; ignored with
  /// colour_edges and for grey images.
  double colour_supplement = 0.4;
  /// The high hysteresis threshold is this quantile of the gradient magnitudes of all pixels
  /// (self-adjusting to contrast and texture); the low threshold is low_ratio times it.
  double high_quantile = 0.88;
  double low_ratio = 0.4;
  double min_high_threshold = 20;   ///< floor for the high threshold (Sobel L2 units on 0..255)
  int min_chain_length = 8;         ///< shorter edgel chains are dropped
  double line_tolerance = 1.3;      ///< max edgel distance from a straight piece
  double min_line_length = 8;       ///< shorter straight pieces are not kept as lines
  double arc_tolerance = 1.5;       ///< max edgel distance from the ellipse fitted to an arc
  double min_arc_turning_deg = 25;  ///< arcs must turn at least this much in total
};

/// Everything the grouping stage works on.
struct Primitives {
  cv::Mat edges;  ///< CV_8U 255 on edgels
  std::vector<std::vector<cv::Point>> chains;
  std::vector<LineSegment> lines;
  /// (a, b): lines made from consecutive pieces of one edgel chain, a's end 1 next to b's end 0.
  std::vector<std::pair<int, int>> chain_neighbours;
  std::vector<Arc> arcs;
  double high_threshold = 0, low_threshold = 0;  ///< the thresholds chosen for this image
};

/// Canny edges (thresholds from the gradient statistics of the image), edgel chains, line
/// segments and arcs. image: CV_8UC1 grey or CV_8UC3 BGR (used as grey unless
/// options.colour_edges). Throws blort::Error on an empty or wrong-type image.
Primitives extractPrimitives(const cv::Mat& image, const PrimitiveOptions& options = {});

/// Traces 8-connected edgel chains in a binary edge image, breaking them at branch points.
std::vector<std::vector<cv::Point>> traceChains(const cv::Mat& edges, int min_length);

}  // namespace blort::detector
