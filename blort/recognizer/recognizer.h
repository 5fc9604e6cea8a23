#pragma once
// Object recognition (BLORT §V): SIFT matched against each object's codebook, each match expanded
// to its 3D candidates, camera_T_object from RANSAC over P3P with probabilistic termination.
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/se3.h"
#include "blort/recognizer/features.h"
#include "blort/recognizer/object_model.h"
#include "blort/recognizer/outline_alignment.h"
#include "blort/recognizer/pose_ransac.h"

namespace blort {

/// Parameters of recognition.
struct RecognizerConfig {
  FeatureConfig features;
  std::string matcher = "flann";  ///< "flann" (randomised kd-trees) or "brute" (exact)
  double ratio = 0.8;             ///< Lowe's ratio test: nearest / second-nearest entry distance
  /// Take the ratio to the nearest entry of *another surface point*: of the 6 nearest entries,
  /// those sharing a 3D location (within 4 mm) with the nearest are skipped. The mean shift
  /// leaves one point seen from two keyframes as two entries 0.1-0.25 apart, which the plain
  /// test rejects although the match is unambiguous in 3D (Table I: README).
  bool ratio_to_other_point = true;
  /// Match in RootSIFT space (Arandjelovic & Zisserman 2012): each descriptor is L1-normalised
  /// and square-rooted, so Euclidean distance compares like the Hellinger kernel, which
  /// weights the many small histogram bins against the few large ones better than L2 on SIFT.
  /// Applied to the codebook means when an object is added and to the image's descriptors.
  bool root_sift = true;
  int flann_trees = 4;      ///< kd-trees of the FLANN index
  int flann_checks = 64;    ///< leaves visited per FLANN query
  int max_candidates = 8;   ///< 3D locations tried per match (entries with more keep the first)
  PoseRansacConfig ransac;  ///< RANSAC over P3P with BLORT's termination (pose_ransac.h)
  /// Final polish of the chosen pose: Levenberg-Marquardt on the matches within this many
  /// pixels of it only (two rounds; 0: off). The pose refined at inlier_px (4 px) is pulled by
  /// matches that are inliers by a wrong candidate a few pixels off; on small objects that is a
  /// centimetre of depth. Table I at 0.5 m: 82.5 -> 87.5% (normal), 66.2 -> 67.5% (dim).
  double polish_px = 1.5;
  /// After the polish, align the pose's projected contour with the image's oriented edgels,
  /// the polished pose's inliers held in place (outline_alignment.h; keys outline_*).
  bool outline_alignment = true;
  OutlineAlignmentConfig outline;
  /// The aligned pose is taken only if its oriented outline support (the share of its outline
  /// on image edges of the same orientation) exceeds the polished pose's by this much.
  double outline_min_gain = 0.05;
  /// Pose-guided re-matching: once RANSAC has hypotheses, every free image feature is matched
  /// again without the ratio test, to all of its nearest entries (up to 6, at most
  /// 2 * max_candidates locations) whose distance is within 1 / rematch_ratio of its nearest
  /// one (0: off). The hypotheses are refined on that larger set, and the detection's inliers
  /// and confidence count it. The ratio test is a good filter for *sampling*, but it throws
  /// away correct matches whose entry has a near twin (repeated print) and, in dim, noisy
  /// images, most of them; at a given pose their candidates' projections tell them apart.
  /// RANSAC still needs min_inliers ratio-test inliers, hypotheses are compared and the final
  /// polish fits on the ratio-test matches (chance inliers among the re-matches pull a small
  /// object's depth). Table I with the oriented outline (features.h, edgeMap) and seeded trees:
  /// 87.5 -> 91.2% (0.5 m normal), 67.5 -> 81.2% (0.5 m dim), 8.8 -> 11.2% and 3.8 -> 6.2%
  /// (1 m), false positives 3/0/0/0 -> 0/0/0/0 with min_confidence 0.2.
  double rematch_ratio = 0.7;
  int min_inliers = 12;  ///< fewer inliers: no detection
  /// p(o|m,f) = n_inlier / n_detected below this: no detection. With re-matching, Table I's
  /// correct detections at 0.5 m had >= 0.21 and detections of objects not shown mostly
  /// <= 0.18 (among ratio-test inliers alone both lie at 0.1-0.2, hence 0.1 without it).
  double min_confidence = 0.2;
  int max_instances = 3;  ///< detections per object and image (found one after another)
  /// Detections of different objects compete for image regions: one whose projected silhouette
  /// is covered by more than this share by a detection with more inliers is dropped (two solid
  /// objects cannot both be seen in one place; similar print otherwise gives a second object
  /// on top of the true one). 1 disables.
  double max_overlap = 0.5;
  /// Seed of RANSAC and of the FLANN trees (cv::theRNG() is set to seed + object index while
  /// each index is built, then restored): results do not depend on what ran before.
  unsigned seed = 1;
  /// Throws blort::Error naming the bad field by its YAML key, with the range it must lie in.
  void validate() const;
  /// Reads a YAML file (flat keys: features_*, ransac_* and the field names above; any subset,
  /// the rest keep their defaults) and validates it; throws blort::Error naming file and key.
  static RecognizerConfig load(const std::string& path);
  void save(const std::string& path) const;  ///< writes every key (a template to edit)
};

/// One recognised object instance.
struct Detection {
  int object = -1;  ///< index as returned by Recognizer::addObject
  std::string name;
  Isometry3d camera_T_object = Isometry3d::Identity();
  double confidence = 0;  ///< p(o|m,f) = inliers / detected
  int inliers = 0;        ///< n_inlier: image features consistent with the pose (re-matches)
  int detected = 0;       ///< n_detected: image features inside the projected silhouette
  int matches = 0;        ///< image features that passed the ratio test
  int iterations = 0;     ///< RANSAC iterations run
  /// Share of the projected outline that lies on image edges of the outline's orientation
  /// (within ~34 deg): a check of the pose independent of the features (0 without an edge map).
  double outline_support = 0;
  /// Other distinct refined hypotheses that tied with camera_T_object (cost within 1.15x on
  /// the ratio-test matches), best first: a render-and-compare check (Tracker::setPose with
  /// candidates) can settle what the features cannot, e.g. a box face's mirrored tilt.
  std::vector<Isometry3d> alternatives;
};

/// Time of the last recognize() call (milliseconds).
struct RecognitionTimes {
  double features_ms = 0;         ///< undistortion + SIFT (shared by all objects)
  std::vector<double> object_ms;  ///< per object: matching + RANSAC + refinement
};

/// Recognises learned objects in frames of one camera. Not thread-safe; use one per thread.
class Recognizer {
 public:
  explicit Recognizer(const Camera& camera, const RecognizerConfig& config = {});
  ~Recognizer();
  Recognizer(const Recognizer&) = delete;
  Recognizer& operator=(const Recognizer&) = delete;

  /// Adds an object (copies its mesh and codebook, builds the matcher index); returns its index.
  int addObject(const ObjectModel& object);
  size_t objectCount() const;
  const std::string& objectName(int object) const;

  /// SIFT of a frame (BGR or grey, camera size; undistorted here). Throws on a bad frame.
  ImageFeatures detect(const cv::Mat& frame) const;
  /// Detections of one object among already detected features (best first).
  std::vector<Detection> recognize(const ImageFeatures& features, int object);
  /// Detections of all (or the listed) objects in a frame, best first per object; detections
  /// of different objects that overlap (RecognizerConfig::max_overlap) keep only the stronger.
  std::vector<Detection> recognize(const cv::Mat& frame, const std::vector<int>& objects = {});
  const RecognitionTimes& lastTimes() const;
  const Camera& camera() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace blort
