#pragma once
// Detection-initialised tracking: the shape detector finds the objects on the ground, each one
// becomes a tracked model (its lifted mesh, pose and a colour texture captured at detection),
// and detection re-runs at a low rate to pick up objects that appear later without adding
// duplicates of the ones already tracked.
//
//   blort::detector::DetectAndTrack dt(camera, world_T_camera);
//   for (each frame) { auto r = dt.process(frame); for (auto& e : r.estimates) ...; }
#include <memory>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/se3.h"
#include "blort/detector/detector.h"
#include "blort/tracker/config.h"
#include "blort/tracker/tracker.h"

namespace blort::detector {

/// Parameters of DetectAndTrack (detector and tracker have their own configs).
struct DetectAndTrackConfig {
  DetectorConfig detector;          ///< used on the first frame (its budget_ms included)
  double redetect_budget_ms = 120;  ///< detection time on the re-detection frames
  /// Re-run detection every this many frames (0: detect on the first frame only).
  int detect_every = 30;
  /// A detection is the same object as a tracked one when their 3D centres are closer than
  /// this fraction of the larger of the two objects' largest extents, or when its centre
  /// projects into the tracked object's image bounding box.
  double duplicate_fraction = 0.5;
  /// Capture each new object's colour texture from the frame it was detected in.
  bool capture_texture = true;
  /// The camera moves over static objects: each re-detection frame's ground pose is derived
  /// from the best tracked object (world_T_object known from its detection) instead of the
  /// fixed world_T_camera. Off: the camera is static and world_T_camera holds for all frames.
  bool camera_moves = false;
  /// Tracks below this confidence are not used to derive the ground pose.
  double min_ground_confidence = 0.3;
  int max_objects = 16;  ///< never track more objects than this
  /// Throws blort::Error on out-of-range values.
  void validate() const;
};

/// One tracked object and the detection that started it.
struct TrackedDetection {
  int id = -1;          ///< tracker object id (also the `object` column of the CSV)
  int first_frame = 0;  ///< frame index of the detection
  DetectedShape detection;
  int reinitialisations = 0;  ///< times a lost track was re-started from a new detection
};

/// What process() did on one frame.
struct DetectAndTrackFrame {
  std::vector<ObjectEstimate> estimates;  ///< one per tracked object (new ones included)
  std::vector<int> new_ids;               ///< objects added on this frame
  std::vector<int> reinitialised_ids;     ///< lost tracks re-started from a detection
  bool detected = false;                  ///< detection ran on this frame
  size_t detections = 0;                  ///< shapes the detector reported (before de-duplication)
  double detect_ms = 0, track_ms = 0;
};

/// Tracker whose objects come from the basic-shape detector (see file comment).
class DetectAndTrack {
 public:
  /// world_T_camera: camera pose over the ground (z = 0, z up) for the first frame (for every
  /// frame unless config.camera_moves). Throws blort::Error on invalid configs or no GL.
  DetectAndTrack(const Camera& camera, const Isometry3d& world_T_camera,
                 const DetectAndTrackConfig& config = {}, const TrackerConfig& tracker_config = {});
  /// Tracks the frame (BGR or grey, camera size, distorted as captured), then detects on it when
  /// due and starts tracks for new objects. Throws blort::Error on empty or wrong-size frames.
  DetectAndTrackFrame process(const cv::Mat& frame);

  const std::vector<TrackedDetection>& objects() const { return objects_; }
  const Tracker& tracker() const { return *tracker_; }
  Tracker& tracker() { return *tracker_; }
  /// The ground pose used for the last detection.
  const Isometry3d& lastWorldTCamera() const { return world_T_camera_; }
  int framesProcessed() const { return frame_index_; }

 private:
  /// The ground pose for the current frame (see DetectAndTrackConfig::camera_moves).
  Isometry3d currentWorldTCamera(const std::vector<ObjectEstimate>& estimates) const;
  /// Index into objects_ of the tracked object that `shape` duplicates, or -1.
  int findDuplicate(const DetectedShape& shape, const std::vector<ObjectEstimate>& estimates) const;
  void detectAndAdd(const cv::Mat& frame, double budget_ms, DetectAndTrackFrame& out);
  /// Image bounding box of a tracked object's mesh at a pose (empty when behind the camera).
  cv::Rect projectedBox(const DetectedShape& shape, const Isometry3d& camera_T_object) const;

  Camera camera_;
  DetectAndTrackConfig config_;
  Isometry3d world_T_camera_;
  std::unique_ptr<Tracker> tracker_;
  Undistorter undistorter_;
  std::vector<TrackedDetection> objects_;
  int frame_index_ = 0;
};

/// Largest extent of a detected shape (metres): box edge or cylinder diameter / height.
double largestExtent(const DetectedShape& shape);

}  // namespace blort::detector
