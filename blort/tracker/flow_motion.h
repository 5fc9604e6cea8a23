#pragma once
// Inter-frame motion of a tracked object measured from its own image texture (optical flow),
// used as the particle filter's prediction in place of the constant-velocity extrapolation.
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"

namespace blort {

/// Parameters of the flow measurement (TrackerConfig::flow, YAML keys flow_*).
struct FlowConfig {
  /// Measure the motion by optical flow (false: the motion model only). Off by default: on
  /// blort_eval's full suite at 4x200 it is no gain (boxes 94.8% without, 93.7% with;
  /// docs/tracker.md, "Optical-flow prediction"); `blort bench`'s box sequence at 2x50 / 3x100 /
  /// 4x300 / 4x200: 77.3 / 96.0 / 93.3 / 98.0% of frames without, 92.0 / 83.3 / 97.3 / 83.3% with.
  bool enabled = false;
  int max_points = 120;          ///< Shi-Tomasi corners tracked per object and frame
  double min_distance_px = 5;    ///< least distance between two corners (pixels)
  double corner_quality = 0.01;  ///< corner response relative to the object's strongest (0,1)
  /// Corners closer than this to the projected outline are skipped (pixels): a window that
  /// straddles the outline sees the background, which moves otherwise. With a 21 px window
  /// and 3 px the tracks near the outline threw single frames' predictions several degrees off,
  /// and the box sequences at 0.8 m of blort_eval lost (regular variant 94.8% against 97.0%
  /// at a 13 px window and 7 px; both before the RANSAC and the information gate).
  int border_px = 7;
  int window_px = 13;            ///< Lucas-Kanade window side (pixels)
  int pyramid_levels = 3;        ///< Lucas-Kanade pyramid levels above the image
  double max_fb_error_px = 0.7;  ///< forward-backward disagreement that drops a track (pixels)
  /// The pose is a maximum a posteriori fit: the tracks' reprojection errors (each with sigma
  /// pixel_sigma_px, robust: Huber, then Tukey) against a Gaussian prior on the motion model's
  /// prediction (sigma per axis: prior_rotation_deg about the object's centre,
  /// prior_translation_rel times its bounding radius). Directions the tracks hardly see (depth
  /// and tilt of a small, distant object, where a tilt of 1 deg moves the print by a tenth of a
  /// pixel) so stay with the prediction instead of taking the tracks' noise. blort_eval full
  /// suite, regular variant: prior 2 / 1 deg 97.0 / 97.5% (boxes 95.9 / 97.1%; before the
  /// RANSAC and the information gate).
  double pixel_sigma_px = 0.5;
  double prior_rotation_deg = 1.0;
  double prior_translation_rel = 0.1;
  double inlier_px = 2.0;         ///< reprojection error of an inlier track at the fit (pixels)
  int min_inliers = 12;           ///< fewer inliers: no measurement (the motion model predicts)
  double min_inlier_ratio = 0.5;  ///< of the forward-backward consistent tracks, else none
  /// No measurement unless the inliers determine every direction of the motion at least this
  /// many times as surely as the prior does (smallest eigenvalue of their information, in
  /// units of the prior's): a small or distant object whose tilt the tracks cannot see keeps
  /// the motion model's prediction as a whole. 0 accepts every fit.
  double min_information = 1.0;
  /// The tracker takes the flow's prediction only where it matches the frame's edges at least
  /// as well as the motion model's (two view-corrected evaluations; Tracker).
  bool check_edges = false;
};

/// One frame as the flow sees it, built once and shared by every object's flow.
struct FlowFrame {
  cv::Mat grey;                  ///< 8-bit grey
  std::vector<cv::Mat> pyramid;  ///< cv::buildOpticalFlowPyramid of grey
};

/// The flow's view of an undistorted BGR or grey 8-bit frame; throws blort::Error otherwise.
FlowFrame makeFlowFrame(const cv::Mat& image, const FlowConfig& config);

/// Measures one object's motion between two frames: Shi-Tomasi corners of the previous frame
/// inside the object's projected silhouette (at the previous estimate) are back-projected onto
/// the mesh, followed into the new frame by pyramidal Lucas-Kanade (started at their predicted
/// positions, checked forward-backward), and the object's pose in the new frame is the RANSAC
/// PnP of those 3D-2D pairs. Occluders, background corners and the mesh's inexactness end up
/// as outliers; too few inliers give no measurement.
class FlowMotion {
 public:
  /// camera: intrinsics of the undistorted frames. Throws blort::Error on an invalid config.
  FlowMotion(const Mesh& mesh, const Camera& camera, const FlowConfig& config);

  /// camera_T_object in the new frame, or nothing when the flow does not determine it.
  /// previous_camera_T_object: the estimate in `previous`; predicted_camera_T_object: the
  /// motion model's guess for `current` (start of the flow search and of the PnP).
  std::optional<Isometry3d> measure(const FlowFrame& previous, const FlowFrame& current,
                                    const Isometry3d& previous_camera_T_object,
                                    const Isometry3d& predicted_camera_T_object);

  /// Inliers of the last successful measurement (diagnostics, tests).
  int lastInliers() const { return last_inliers_; }

 private:
  /// Pixel mask of the mesh's front faces at camera_T_object, shrunk by border_px, in `roi`.
  cv::Mat silhouetteMask(const Isometry3d& camera_T_object, cv::Rect& roi) const;
  /// Corners of the previous frame inside `mask` (in `roi`), back-projected onto the mesh and
  /// followed into the current frame: their object points and new pixels, consistent tracks only.
  void followCorners(const FlowFrame& previous, const FlowFrame& current, const cv::Rect& roi,
                     const cv::Mat& mask, const Isometry3d& previous_camera_T_object,
                     const Isometry3d& predicted_camera_T_object,
                     std::vector<Eigen::Vector3d>& object_points,
                     std::vector<Eigen::Vector2d>& pixels) const;
  /// Indices of the tracks that agree on one rigid motion (RANSAC; all when it finds none).
  std::vector<size_t> rigidConsensus(const std::vector<Eigen::Vector3d>& object_points,
                                     const std::vector<Eigen::Vector2d>& pixels) const;
  /// The MAP pose (see FlowConfig) from object points and their tracked pixels; inliers counted.
  Isometry3d fitPose(const std::vector<Eigen::Vector3d>& object_points,
                     const std::vector<Eigen::Vector2d>& pixels, const Isometry3d& predicted,
                     int& inliers, double& information) const;
  /// Object-frame point where the viewing ray through `pixel` first meets the mesh.
  std::optional<Eigen::Vector3d> backProject(const Isometry3d& camera_T_object,
                                             const cv::Point2f& pixel) const;

  Mesh mesh_;
  Eigen::Vector3d centre_;  // bounding-sphere centre (object frame): rotations turn about it
  double radius_;           // bounding radius (metres): translation prior scale
  Camera camera_;
  FlowConfig config_;
  int last_inliers_ = 0;
};

}  // namespace blort
