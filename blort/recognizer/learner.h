#pragma once
// Learning by showing (BLORT §V): SIFT features of keyframes mapped onto the mesh at the
// tracked pose, collected into the object's codebook; VideoLearner drives the tracker.
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <set>
#include <string>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/recognizer/codebook.h"
#include "blort/recognizer/features.h"
#include "blort/recognizer/object_model.h"
#include "blort/tracker/tracker.h"

namespace blort {

/// Parameters of learning.
struct LearnConfig {
  FeatureConfig features;
  CodebookConfig codebook;
  /// A feature is kept only on a face seen frontally enough: the angle between the face normal
  /// and the direction from the surface point to the camera must be below this (the view ray
  /// . normal < -cos(angle)). SIFT of strongly foreshortened texture does not repeat.
  double max_view_angle_deg = 65.0;
  /// Keypoints closer than this (pixels) to the projected silhouette boundary are dropped: their
  /// descriptor window straddles background.
  int silhouette_margin_px = 4;
  /// Auto keyframes: the viewing direction (object centre -> camera, object frame) must differ
  /// by more than this from every earlier keyframe (Lowe: SIFT repeats up to ~30 deg, so 20 deg
  /// steps overlap). ViSP cube, frames 0-99 spanning 22 deg: 25 gave one keyframe and 29 of
  /// frames 100-217 recognised, 20 gives two and 85 (84 within 1 cm / 5 deg of the tracker).
  double keyframe_min_angle_deg = 20.0;
  /// Auto keyframes: smoothed tracker confidence needed besides quality GOOD (0.45 by default):
  /// features are mapped with the tracked pose, so a doubtful pose would poison the codebook.
  double keyframe_min_confidence = 0.6;
  /// Auto keyframes: the frame's Laplacian variance over the object must reach this fraction of
  /// the median of the previous sharpness_window frames (rejects motion-blurred frames).
  /// Before mapping a keyframe's features, verify and correct its (tracked) pose on the features
  /// it shares with earlier keyframes: ratio-test matches against the codebook whose 3D point
  /// reprojects within verify_search_px of the tracked pose, RANSAC PnP (3 px) and
  /// Levenberg-Marquardt on the inliers. With >= verify_min_inliers inliers and agreement within
  /// verify_max_m / verify_max_deg the corrected pose maps the features; a larger disagreement
  /// skips the keyframe (doubtful track); fewer inliers (a new side) keep the tracked pose.
  /// Tracking errors of several millimetres would otherwise be baked into the 3D points.
  bool refine_keyframe_pose = true;
  double verify_search_px = 40.0;
  double verify_max_m = 0.015;
  double verify_max_deg = 5.0;
  int verify_min_inliers = 15;
  /// ... and the corrected pose is taken only if it puts this factor more of those matches
  /// within 3 px than the tracked pose does (the same test moves a pose in the keyframe
  /// adjustment below). Where the tracked pose already explains them, a correction is feature
  /// noise along a weakly observed direction: on the ViSP cube a tracked keyframe pose that
  /// agreed with ViSP to 0.1 mm was "corrected" by 15 mm in depth (1 = any correction).
  double verify_min_gain = 1.25;
  /// Rounds of keyframe adjustment in finish(): each keyframe's pose is re-estimated from the 3D
  /// points the other keyframes gave its features (same codebook entry), then all features are
  /// cast onto the mesh again; pulls single keyframes with tracking errors onto the consensus.
  int adjust_rounds = 3;
  /// Each keyframe is also learned as seen from farther away: its image scaled by
  /// zoom_out_step, zoom_out_step^2, ... (zoom_out_views scales; INTER_AREA, i.e. the object at
  /// 1 / step times the distance), SIFT detected there and mapped back to the keyframe's pixels.
  /// SIFT's scale invariance does not carry the fine print of a 0.45 m view to an object
  /// 2x farther: its features are then below the finest detected scale, and the features that
  /// do appear at the coarser scales are not those learned (Table I at 1 m: README).
  int zoom_out_views = 2;
  double zoom_out_step = 0.7;
  /// VideoLearner: re-initialise the tracker at a keyframe's corrected pose. Off by default:
  /// the reset drops the tracker's motion model, which on fast turntable motion lost the track.
  bool correct_tracker = false;
  double sharpness_ratio = 0.7;
  int sharpness_window = 9;
  /// Throws blort::Error naming the bad field by its YAML key, with the range it must lie in.
  void validate() const;
  /// Reads a YAML file (flat keys: features_*, codebook_* and the field names above; any
  /// subset) and validates it; throws blort::Error naming file and key.
  static LearnConfig load(const std::string& path);
  void save(const std::string& path) const;  ///< writes every key (a template to edit)
};

/// Collects keyframe features of one object into a codebook.
class ObjectLearner {
 public:
  ObjectLearner(const Camera& camera, const Mesh& mesh, const LearnConfig& config = {});

  /// Learns one view: detects SIFT in the frame (distorted frames are undistorted first), keeps
  /// features inside the eroded silhouette on faces seen within max_view_angle_deg, casts each
  /// keypoint's ray onto the mesh and adds the descriptors with their 3D points as one batch.
  /// Returns the number of features learned. Throws blort::Error on a bad frame or pose.
  /// A view whose shared features contradict the pose (see refine_keyframe_pose) is skipped
  /// (returns 0) unless trust_pose, which keeps the given pose (e.g. an explicit keyframe list).
  int addView(const cv::Mat& frame, const Isometry3d& camera_T_object, int frame_index,
              bool trust_pose = false);

  /// Smallest angle (degrees) between this pose's viewing direction and any keyframe's; 180
  /// when there is none.
  double angleToNearestKeyframe(const Isometry3d& camera_T_object) const;

  size_t viewCount() const { return keyframes_.size(); }
  const Codebook& codebook() const { return codebook_; }
  const std::vector<Keyframe>& keyframes() const { return keyframes_; }

  /// The learned object with the given (e.g. texture-captured) mesh, which must have the same
  /// geometry as the one learned on.
  ObjectModel finish(const std::string& name, const Mesh& mesh, const std::string& source) const;

 private:
  /// Re-estimates each keyframe's pose from the 3D points the other keyframes gave the same
  /// codebook entries, then casts all features onto the mesh again (adjust_rounds rounds).
  void adjustKeyframes(Codebook& book, std::vector<Keyframe>& keyframes) const;
  /// A keyframe's features mapped onto the mesh: descriptors and their samples (3D points).
  struct MappedFeatures {
    cv::Mat descriptors;
    std::vector<CodebookSample> samples;
  };
  /// The features inside the eroded silhouette `mask` on faces seen within
  /// max_view_angle_deg, each with its 3D point (ray cast with camera_T_object).
  MappedFeatures mapFeatures(const ImageFeatures& features, const cv::Mat& mask,
                             const Isometry3d& camera_T_object, int view) const;
  /// SIFT of the keyframe's ROI scaled down as zoom_out_* asks, keypoints (position and size)
  /// in the keyframe's own pixels; `mask` is the eroded silhouette (image size).
  ImageFeatures zoomedOutFeatures(const cv::Mat& image, const cv::Mat& mask, cv::Rect roi) const;
  /// The keyframe pose verified on features shared with earlier keyframes: the recognised pose,
  /// the input pose (nothing recognised), or nothing (recognition contradicts the track).
  std::optional<Isometry3d> verifyPose(const ImageFeatures& features,
                                       const Isometry3d& camera_T_object) const;

  Camera camera_;
  Undistorter undistorter_;
  Mesh mesh_;
  LearnConfig config_;
  Codebook codebook_;
  std::vector<Keyframe> keyframes_;
  MappedFeatures zoomed_;  ///< zoomed-out features of all keyframes, added in finish()
};

/// What VideoLearner did with one frame.
struct LearnFrameStatus {
  int frame = 0;
  ObjectEstimate estimate;
  double sharpness = 0;   ///< Laplacian variance over the object's box
  bool keyframe = false;  ///< features were learned from this frame
  int features_added = 0;
  bool texture_captured = false;
};

/// Learning from a video: tracks the object from an initial pose (texture capture included),
/// picks keyframes (automatically or from a list) and learns their features.
class VideoLearner {
 public:
  /// keyframes: frame numbers to learn at; empty = automatic (quality GOOD, state OK, new
  /// viewpoint, sharp). Throws blort::Error on bad config / pose.
  VideoLearner(const Camera& camera, const Mesh& mesh, const Isometry3d& initial_camera_T_object,
               const TrackerConfig& tracker_config, const LearnConfig& config,
               std::set<int> keyframes = {});
  ~VideoLearner();

  /// Tracks and (maybe) learns the next frame.
  LearnFrameStatus process(const cv::Mat& frame);
  const ObjectLearner& learner() const { return learner_; }
  Tracker& tracker() { return *tracker_; }
  /// The object with the tracker's texture-captured mesh.
  ObjectModel finish(const std::string& name, const std::string& source) const;

 private:
  LearnConfig config_;
  std::unique_ptr<Tracker> tracker_;
  int id_ = 0;
  ObjectLearner learner_;
  std::set<int> keyframes_;
  std::vector<double> sharpness_history_;
  int frame_ = 0;
};

}  // namespace blort

namespace blort {

/// Camera poses of a turntable learning session (the paper's rule of thumb: views around the
/// object plus top and bottom): `around` views at equal azimuth steps about the object's z axis
/// for each elevation (degrees above the object's xy plane), then the top and bottom views when
/// top_bottom. The object's bounding centre is on the optical axis at distance_m; the object's
/// z axis points up in the image (-y) at elevation 0.
std::vector<Isometry3d> turntablePoses(const Mesh& mesh, double distance_m, int around,
                                       const std::vector<double>& elevations_deg, bool top_bottom);

/// camera_T_object looking at the object's bounding centre from azimuth/elevation (degrees) at
/// distance_m, rolled by roll_deg about the optical axis and with the centre at pixel offset
/// (0,0) from the principal point shifted by centre_offset_m in the camera xy plane.
Isometry3d viewPose(const Mesh& mesh, double azimuth_deg, double elevation_deg, double roll_deg,
                    double distance_m,
                    const Eigen::Vector2d& centre_offset_m = Eigen::Vector2d::Zero());

}  // namespace blort
