#pragma once
// SIFT features (OpenCV's cv::SIFT) of an undistorted frame, with unit-length descriptors.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace blort {

/// Parameters of the SIFT detector (OpenCV names; see cv::SIFT::create).
struct FeatureConfig {
  /// Strongest keypoints kept per image (0: all; a cap lets background clutter crowd out the
  /// features of a small object).
  int max_features = 0;
  int octave_layers = 3;             ///< scale levels per octave
  double contrast_threshold = 0.03;  ///< DoG contrast threshold (OpenCV default 0.04; lower finds
                                     ///< more features on low-contrast, dim images)
  double edge_threshold = 10;        ///< principal-curvature ratio limit (edge-like responses)
  double sigma = 1.6;                ///< Gaussian of octave 0 (pixels)
  /// Stretch grey levels linearly so that this fraction of pixels saturates at each end before
  /// detection (0 disables): SIFT's contrast threshold is absolute, so a dim frame would lose
  /// most of its features.
  double stretch_fraction = 0.005;
  /// Throws blort::Error naming the first bad field.
  void validate() const;
};

/// Keypoints of one image and their descriptors.
struct ImageFeatures {
  std::vector<cv::KeyPoint> keypoints;  ///< pixel coordinates of the (undistorted) image
  cv::Mat descriptors;                  ///< CV_32F, one 128-d row per keypoint, L2 norm 1
  /// Optional CV_8U image-size oriented edge map (edgeMap()); the recogniser uses it to tell
  /// near-tied poses apart by their projected outlines.
  cv::Mat edges;
  /// Optional CV_8U image-size oriented edgels (orientedEdgels()), for outline alignment.
  cv::Mat edgels;
  size_t size() const { return keypoints.size(); }
};

/// Detects SIFT in a BGR or grey image, optionally only where mask != 0 (CV_8U, image size;
/// the contrast stretch is measured inside the mask).
/// Descriptors are rescaled to unit L2 norm so that distances live in [0, 2] and the codebook
/// bandwidth is independent of OpenCV's internal scaling. Throws blort::Error on an empty image.
ImageFeatures detectFeatures(const cv::Mat& image, const FeatureConfig& config,
                             const cv::Mat& mask = cv::Mat());

/// Orientation bins of edgeMap(): gradient orientation mod 180 deg in 22.5 deg steps.
constexpr int kEdgeOrientationBins = 8;
/// The edgeMap() bin of a gradient (gx, gy) (orientation mod 180 deg).
int orientationBin(float gx, float gy);

/// Oriented edges of a BGR or grey 8-bit image: adaptiveCanny() edgels (blur 1 px, high = 85%
/// quantile of the gradient magnitudes, low = 0.4 high, so dim images keep their outlines),
/// each spread over 2 px into the bit of its gradient orientation bin: CV_8U, bit b set where
/// an edgel of orientation bin b lies within 2 px. A pose's outline is supported where the
/// image has an edge *running the same way*, not merely any printed edge.
cv::Mat edgeMap(const cv::Mat& image);
/// The edgels of edgeMap() before spreading: bit orientationBin() set on each edgel (one bit).
cv::Mat orientedEdgels(const cv::Mat& image);
/// edgeMap() from orientedEdgels(): each bit spread over 2 px (5x5).
cv::Mat spreadEdgels(const cv::Mat& edgels);

/// Variance of the Laplacian of the grey image inside roi: a standard focus/sharpness measure
/// (blur removes high frequencies and lowers it).
double laplacianVariance(const cv::Mat& image, cv::Rect roi);

}  // namespace blort
