#pragma once
// Automatic initialisation and recovery (BLORT §V, Fig. 7): the tracker follows learned objects,
// the recogniser finds them at the start and whenever a track is lost, and re-initialises it.
#include <future>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "blort/recognizer/object_model.h"
#include "blort/recognizer/recognizer.h"
#include "blort/tracker/tracker.h"

namespace blort {

/// When and how recognition (re-)initialises the tracker.
struct RecoveryConfig {
  /// Recognition; its min_confidence is the confidence p(o|m,f) needed to (re-)initialise.
  RecognizerConfig recognizer;
  /// true: recognition runs in a worker thread on the newest frame while tracking continues
  /// (its pose, a few frames old, re-initialises the tracker, which snaps onto the object);
  /// false: recognition runs inline on the frame that needs it (deterministic, slower frames).
  bool asynchronous = true;
  /// Synchronous mode: run recognition on at most every n-th frame (bounds the per-frame cost).
  int recognise_every = 1;
  /// Also recognise while a track's quality is BAD but not yet LOST (LOST needs several frames of
  /// low confidence; a cut is caught earlier). Such a track is re-initialised only when the
  /// recognised pose disagrees with it by more than the two limits below.
  bool recognise_when_bad = true;
  double disagreement_m = 0.03;    ///< translation difference that counts as disagreement
  double disagreement_deg = 15.0;  ///< rotation difference that counts as disagreement
  /// Re-initialise from the recognised pose *and* its near-tied alternatives
  /// (Detection::alternatives): the particles start spread over all of them and the tracker's
  /// likelihood picks one on that frame. SIFT inliers cannot tell a box face's mirrored tilt
  /// from the truth; the model's edges can.
  bool try_alternatives = true;
  void validate() const;  ///< throws blort::Error naming the bad field
};

/// Per-object result of one processed frame.
struct RecoveredEstimate {
  int id = -1;
  std::string name;
  bool found = false;        ///< the object has been recognised at least once (estimate is valid)
  bool recovered = false;    ///< the tracker was (re-)initialised from recognition on this frame
  bool first_found = false;  ///< ... and it was the first initialisation
  ObjectEstimate estimate;
};

/// Tracker + recogniser: objects need no initial pose.
class RecoveringTracker {
 public:
  RecoveringTracker(const Camera& camera, const TrackerConfig& tracker_config,
                    const RecoveryConfig& config);
  ~RecoveringTracker();  ///< waits for a running recognition
  RecoveringTracker(const RecoveringTracker&) = delete;
  RecoveringTracker& operator=(const RecoveringTracker&) = delete;

  /// Adds a learned object (its mesh and texture to the tracker, its codebook to the recogniser).
  int addObject(const ObjectModel& object);
  /// Processes one frame: applies finished recognitions, starts new ones where needed and tracks.
  std::vector<RecoveredEstimate> process(const cv::Mat& frame);
  /// Waits for a running asynchronous recognition (e.g. at the end of a video).
  void waitForRecognition();

  Tracker& tracker() { return *tracker_; }
  int recognitionsRun() const { return recognitions_; }
  double meanRecognitionMs() const { return recognitions_ ? recognition_ms_ / recognitions_ : 0; }

 private:
  struct Job {
    std::vector<int> objects;
    std::vector<Detection> detections;
    double ms = 0;
  };
  std::vector<int> objectsNeedingRecognition() const;
  Job recognise(const cv::Mat& frame, std::vector<int> objects);
  void apply(const Job& job, std::vector<RecoveredEstimate>& out);

  RecoveryConfig config_;
  std::unique_ptr<Tracker> tracker_;
  std::unique_ptr<Recognizer> recognizer_;
  std::vector<std::string> names_;
  std::vector<bool> found_;
  std::vector<ObjectEstimate> last_;
  std::future<Job> pending_;
  int frame_ = 0;
  int recognitions_ = 0;
  double recognition_ms_ = 0;
};

}  // namespace blort
