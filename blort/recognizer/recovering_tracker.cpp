#include "blort/recognizer/recovering_tracker.h"

#include <chrono>
#include <cmath>

#include "blort/core/error.h"

namespace blort {

void RecoveryConfig::validate() const {
  recognizer.validate();
  if (recognise_every < 1) throw Error("recovery.recognise_every must be >= 1");
  if (!(disagreement_m > 0) || !(disagreement_deg > 0))
    throw Error("recovery.disagreement_m / disagreement_deg must be > 0");
}

RecoveringTracker::RecoveringTracker(const Camera& camera, const TrackerConfig& tracker_config,
                                     const RecoveryConfig& config)
    : config_(config),
      tracker_(std::make_unique<Tracker>(camera, tracker_config)),
      recognizer_(std::make_unique<Recognizer>(camera, config.recognizer)) {
  config_.validate();
}

RecoveringTracker::~RecoveringTracker() { waitForRecognition(); }

void RecoveringTracker::waitForRecognition() {
  if (pending_.valid()) pending_.wait();
}

int RecoveringTracker::addObject(const ObjectModel& object) {
  if (pending_.valid()) throw Error("addObject: a recognition is running");
  const int id = tracker_->addModel(object.mesh);
  const int rid = recognizer_->addObject(object);
  if (id != rid) throw Error("addObject: tracker and recogniser ids disagree");
  names_.push_back(object.name);
  found_.push_back(false);
  last_.emplace_back();
  return id;
}

std::vector<int> RecoveringTracker::objectsNeedingRecognition() const {
  std::vector<int> ids;
  for (size_t i = 0; i < found_.size(); ++i) {
    const bool lost = !found_[i] || last_[i].state == TrackState::Lost;
    const bool bad = config_.recognise_when_bad && last_[i].quality == Quality::Bad;
    if (lost || bad) ids.push_back(static_cast<int>(i));
  }
  return ids;
}

RecoveringTracker::Job RecoveringTracker::recognise(const cv::Mat& frame,
                                                    std::vector<int> objects) {
  const auto t0 = std::chrono::steady_clock::now();
  Job job;
  job.objects = std::move(objects);
  job.detections = recognizer_->recognize(frame, job.objects);
  job.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return job;
}

void RecoveringTracker::apply(const Job& job, std::vector<RecoveredEstimate>& out) {
  ++recognitions_;
  recognition_ms_ += job.ms;
  for (int id : job.objects) {
    const Detection* best = nullptr;
    for (const Detection& d : job.detections)
      if (d.object == id && (!best || d.confidence > best->confidence)) best = &d;
    if (!best || best->camera_T_object.translation().z() <= 0) continue;
    const ObjectEstimate& e = last_[id];
    const bool lost = !found_[id] || e.state == TrackState::Lost;
    const bool disagrees =
        (best->camera_T_object.translation() - e.camera_T_object.translation()).norm() >
            config_.disagreement_m ||
        rotationDistance(best->camera_T_object, e.camera_T_object) >
            config_.disagreement_deg * M_PI / 180;
    if (!lost && !disagrees) continue;  // the track is fine where recognition sees the object
    // The recognised pose and its near-tied alternatives: the tracker's likelihood (texture
    // and outline edges of the whole model) chooses among them on this frame.
    std::vector<Isometry3d> candidates{best->camera_T_object};
    if (config_.try_alternatives)
      for (const Isometry3d& alt : best->alternatives)
        if (alt.translation().z() > 0) candidates.push_back(alt);
    tracker_->setPose(id, candidates);
    out[id].recovered = true;
    out[id].first_found = !found_[id];
    found_[id] = true;
  }
}

std::vector<RecoveredEstimate> RecoveringTracker::process(const cv::Mat& frame) {
  if (frame.empty()) throw Error("RecoveringTracker: empty frame " + std::to_string(frame_));
  std::vector<RecoveredEstimate> out(found_.size());
  if (config_.asynchronous) {
    if (pending_.valid() && pending_.wait_for(std::chrono::seconds(0)) == std::future_status::ready)
      apply(pending_.get(), out);
    const std::vector<int> wanted = objectsNeedingRecognition();
    if (!wanted.empty() && !pending_.valid()) {
      const cv::Mat copy = frame.clone();  // the caller may reuse its buffer
      pending_ =
          std::async(std::launch::async, [this, copy, wanted] { return recognise(copy, wanted); });
    }
  } else if (frame_ % config_.recognise_every == 0) {
    const std::vector<int> wanted = objectsNeedingRecognition();
    if (!wanted.empty()) apply(recognise(frame, wanted), out);
  }
  bool any = false;
  for (bool f : found_) any = any || f;
  if (any) {
    const std::vector<ObjectEstimate> estimates = tracker_->track(frame);
    for (size_t i = 0; i < found_.size(); ++i)
      if (found_[i]) last_[i] = estimates[i];
  } else if (frame.cols != tracker_->camera().width() ||
             frame.rows != tracker_->camera().height()) {
    throw Error("RecoveringTracker: frame " + std::to_string(frame_) + " has the wrong size");
  }
  for (size_t i = 0; i < found_.size(); ++i) {
    out[i].id = static_cast<int>(i);
    out[i].name = names_[i];
    out[i].found = found_[i];
    out[i].estimate = last_[i];
  }
  ++frame_;
  return out;
}

}  // namespace blort
