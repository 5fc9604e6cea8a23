#pragma once
// Edge-based refinement of a recognised pose: the mesh's projected contour is pulled onto the
// image's oriented edgels while the matched keypoints stay where they are.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"

namespace blort {

/// A keypoint the aligned pose must keep explaining: its image position and its 3D point.
struct AnchorPoint {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  ///< undistorted image position (pixels)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< object frame (metres)
};

/// Parameters of OutlineAligner (all image distances in pixels).
struct OutlineAlignmentConfig {
  /// Contour-to-edgel distances are truncated: an outline sample farther from every edgel of
  /// its orientation costs as much as one with no edgel at all (occluded or unlit border). The
  /// bound is 1.5x the search step, within [min_truncation_px, truncation_px].
  double truncation_px = 12.0;
  double min_truncation_px = 2.0;
  /// Anchor keypoints' reprojection errors are truncated here (RANSAC's inlier bound).
  double anchor_truncation_px = 4.0;
  /// Also align the folds (> 30 deg) between two visible faces, not only the contour: they
  /// show as a shading or print step.
  bool use_creases = true;
  /// Search the rotation only and solve the translation from the anchors at each rotation (with
  /// at least 6 anchors): the outline then decides the tilt, which keypoints on one face hardly
  /// constrain, and the keypoints the depth, which a print line next to the outline can pull.
  bool translation_from_anchors = true;
  double sample_spacing_px = 3.0;  ///< outline samples along each projected contour edge
  /// Weight of one outline sample against one anchor keypoint. Samples along an edge share its
  /// position error (edgel localisation, gaps filled by clutter), anchors are independent, and
  /// the outline alone leaves a tilt traded against a shift nearly unobservable at 0.5 m.
  double outline_weight = 0.25;
  /// First pattern-search step, as image motion at the outline (Table I: 4 px reached fewer
  /// of the poses 10-20 deg off than 8; 12 no more than 8).
  double initial_step_px = 8.0;
  double final_step_px = 0.25;  ///< the search stops below this step
  void validate() const;        ///< throws blort::Error naming the bad field
};

/// Aligns a mesh's projected contour (the edges between its front- and back-facing faces at a
/// pose, and optionally its creases between two front-facing faces) with an image's oriented
/// edgels, with a set of anchor keypoints held to their pixels. A pose fitted to the keypoints of
/// one nearly frontal face is poorly constrained in tilt and depth (a 9 deg tilt of a 12 cm face at
/// 0.5 m moves its keypoints by about 1.4 px, within the keypoint noise of a dim image), but the
/// object's outline moves by many pixels.
class OutlineAligner {
 public:
  OutlineAligner(const Camera& camera, const Mesh& mesh, const OutlineAlignmentConfig& config);

  /// Cost of a pose: the sum over outline samples of the squared, truncated distance to the
  /// nearest edgel of the sample's orientation (within one orientationBin()), plus the sum over
  /// anchors of the squared, truncated reprojection error (pixels^2).
  /// `edgels`: CV_8U camera-size, bit b set on edgels of orientation bin b (orientedEdgels()).
  struct Result {
    Isometry3d camera_T_object = Isometry3d::Identity();
    double cost = 0;            ///< at the result
    double start_cost = 0;      ///< at the start pose
    int outline_samples = 0;    ///< at the result
    double outline_rms_px = 0;  ///< RMS truncated outline distance at the result
  };
  /// Pattern search in the six pose parameters (rotation about the object's centre and
  /// translation, camera frame), with steps scaled so that each moves the outline by about the
  /// same number of pixels; never returns a pose costing more than the start.
  Result align(const cv::Mat& edgels, const Isometry3d& camera_T_object,
               const std::vector<AnchorPoint>& anchors) const;

 private:
  struct DistanceMaps;
  double cost(const DistanceMaps& maps, const Isometry3d& camera_T_object,
              const std::vector<AnchorPoint>& anchors, double truncation_px, int* samples,
              double* outline_sq) const;

  /// camera_T_object moved by one pattern-search step (pixels at the outline) of one parameter:
  /// 0-2 rotation about the camera axes through the object's centre (step / radius_px rad),
  /// 3-4 sideways (step * z / f), 5 in depth (step * z / radius_px).
  Isometry3d moved(const Isometry3d& camera_T_object, int parameter, double step,
                   double radius_px) const;
  /// Outline truncation at a search step: 1.5 steps within the configured bounds. Coarse steps
  /// see edgels far away, fine ones only near ones, so clutter next to a gap in the object's
  /// outline cannot pull the final pose.
  double truncationAt(double step_px) const;
  /// The pattern search from start, step sizes halving from initial_step_px to final_step_px.
  Isometry3d descend(const DistanceMaps& maps, const Isometry3d& start,
                     const std::vector<AnchorPoint>& anchors, double radius_px) const;
  /// camera_T_object with its translation re-fitted to the anchors (rotation kept).
  Isometry3d anchoredTranslation(const Isometry3d& camera_T_object,
                                 const std::vector<AnchorPoint>& anchors) const;

  Camera camera_;
  OutlineAlignmentConfig config_;
  std::vector<GeometryEdge> edges_;
  Eigen::Vector3d centre_;
  double radius_;
};

}  // namespace blort
