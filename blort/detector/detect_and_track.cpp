#include "blort/detector/detect_and_track.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "blort/core/error.h"

namespace blort::detector {

namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

}  // namespace

cv::Rect DetectAndTrack::projectedBox(const DetectedShape& shape,
                                      const Isometry3d& camera_T_object) const {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const auto& v : shape.mesh.vertices) {
    const Eigen::Vector3d p = camera_T_object * v.cast<double>();
    if (p.z() < 1e-3) return {};
    const Eigen::Vector2d uv = camera_.project(p);
    x0 = std::min(x0, uv.x()), y0 = std::min(y0, uv.y());
    x1 = std::max(x1, uv.x()), y1 = std::max(y1, uv.y());
  }
  if (!(x1 > x0) || !(y1 > y0)) return {};
  return cv::Rect(cv::Point(int(std::floor(x0)), int(std::floor(y0))),
                  cv::Point(int(std::ceil(x1)), int(std::ceil(y1))));
}

double largestExtent(const DetectedShape& shape) {
  if (shape.type == ShapeType::Cuboid) return shape.dimensions.maxCoeff();
  return std::max(2 * shape.dimensions.x(), shape.dimensions.y());
}

void DetectAndTrackConfig::validate() const {
  detector.validate();
  auto bad = [](const std::string& what) { throw Error("detect-and-track config: " + what); };
  if (!(redetect_budget_ms > 0) || !std::isfinite(redetect_budget_ms))
    bad("redetect_budget_ms must be positive");
  if (detect_every < 0) bad("detect_every must be >= 0");
  if (!(duplicate_fraction > 0) || !std::isfinite(duplicate_fraction))
    bad("duplicate_fraction must be positive");
  if (!(min_ground_confidence >= 0 && min_ground_confidence <= 1))
    bad("min_ground_confidence must be in [0, 1]");
  if (max_objects < 1) bad("max_objects must be >= 1");
}

DetectAndTrack::DetectAndTrack(const Camera& camera, const Isometry3d& world_T_camera,
                               const DetectAndTrackConfig& config,
                               const TrackerConfig& tracker_config)
    : camera_(camera),
      config_(config),
      world_T_camera_(world_T_camera),
      tracker_(std::make_unique<Tracker>(camera, tracker_config)),
      undistorter_(camera) {
  config_.validate();
  if (!isValidTransform(world_T_camera))
    throw Error("detect-and-track: world_T_camera is not a valid rigid transform");
}

Isometry3d DetectAndTrack::currentWorldTCamera(const std::vector<ObjectEstimate>& estimates) const {
  if (!config_.camera_moves) return world_T_camera_;
  // The objects stand still on the ground, so each confidently tracked one tells where the
  // camera is: world_T_camera = world_T_object * (camera_T_object)^-1.
  const TrackedDetection* best = nullptr;
  double best_confidence = config_.min_ground_confidence;
  for (const TrackedDetection& o : objects_) {
    const ObjectEstimate& e = estimates[size_t(o.id)];
    if (e.state != TrackState::Ok || e.confidence < best_confidence) continue;
    best = &o;
    best_confidence = e.confidence;
  }
  if (!best) return world_T_camera_;  // nothing reliable: keep the last known ground pose
  return best->detection.world_T_object * estimates[size_t(best->id)].camera_T_object.inverse();
}

int DetectAndTrack::findDuplicate(const DetectedShape& shape,
                                  const std::vector<ObjectEstimate>& estimates) const {
  const Eigen::Vector3d centre = shape.camera_T_object.translation();
  int best = -1;
  double best_ratio = config_.duplicate_fraction;
  for (size_t k = 0; k < objects_.size(); ++k) {
    const TrackedDetection& o = objects_[k];
    const ObjectEstimate& e = estimates[size_t(o.id)];
    if (e.state == TrackState::Lost) continue;  // its pose says nothing; matched by kind below
    const double size = std::max(largestExtent(shape), largestExtent(o.detection));
    const double ratio = (e.camera_T_object.translation() - centre).norm() / size;
    if (ratio < best_ratio) best = int(k), best_ratio = ratio;
  }
  if (best >= 0) return best;
  // Seen in front of a tracked object: a hypothesis from the object's own printed texture (or
  // lifted on a slightly wrong ground pose) lies in 3D apart from it but in the image on it.
  if (centre.z() > 1e-3) {
    const Eigen::Vector2d uv = camera_.project(centre);
    for (size_t k = 0; k < objects_.size(); ++k) {
      const ObjectEstimate& e = estimates[size_t(objects_[k].id)];
      if (e.state == TrackState::Lost) continue;
      const cv::Rect box = projectedBox(objects_[k].detection, e.camera_T_object);
      if (box.contains(cv::Point(int(uv.x()), int(uv.y())))) return int(k);
    }
  }
  // A lost track whose object is detected again (anywhere): same kind and size within 15%.
  for (size_t k = 0; k < objects_.size(); ++k) {
    const TrackedDetection& o = objects_[k];
    if (estimates[size_t(o.id)].state != TrackState::Lost || o.detection.type != shape.type)
      continue;
    const double a = largestExtent(shape), b = largestExtent(o.detection);
    if (std::fabs(a - b) <= 0.15 * std::max(a, b)) return int(k);
  }
  return -1;
}

void DetectAndTrack::detectAndAdd(const cv::Mat& frame, double budget_ms,
                                  DetectAndTrackFrame& out) {
  const auto t0 = Clock::now();
  cv::Mat undistorted;
  undistorter_.apply(frame, undistorted);
  DetectorConfig cfg = config_.detector;
  cfg.budget_ms = budget_ms;
  const Detector detector(camera_, cfg);
  const DetectionResult result = detector.detect(undistorted, world_T_camera_);
  out.detected = true;
  out.detections = result.shapes.size();
  for (const DetectedShape& shape : result.shapes) {
    const int dup = findDuplicate(shape, out.estimates);
    if (dup >= 0) {
      TrackedDetection& o = objects_[size_t(dup)];
      if (out.estimates[size_t(o.id)].state == TrackState::Lost) {
        // Same object found again: restart its track at the detected pose (keeps its texture).
        tracker_->setPose(o.id, shape.camera_T_object);
        ++o.reinitialisations;
        out.reinitialised_ids.push_back(o.id);
        out.estimates[size_t(o.id)] = tracker_->estimate(o.id);
      }
      continue;
    }
    if (int(objects_.size()) >= config_.max_objects) break;
    TrackedDetection o;
    o.id = tracker_->addModel(shape.mesh);
    o.first_frame = frame_index_;
    o.detection = shape;
    tracker_->setPose(o.id, shape.camera_T_object);
    // The tracker's last frame is this one, so the texture comes from the detection frame.
    if (config_.capture_texture) tracker_->captureTexture(o.id);
    objects_.push_back(o);
    out.new_ids.push_back(o.id);
    out.estimates.push_back(tracker_->estimate(o.id));
  }
  out.detect_ms = msSince(t0);
}

DetectAndTrackFrame DetectAndTrack::process(const cv::Mat& frame) {
  DetectAndTrackFrame out;
  const auto t0 = Clock::now();
  // Track first: the tracker undistorts the frame and keeps it for texture capture, and the
  // tracked poses tell detection where the known objects are.
  out.estimates = tracker_->track(frame);
  out.track_ms = msSince(t0);
  const bool due =
      frame_index_ == 0 || (config_.detect_every > 0 && frame_index_ % config_.detect_every == 0);
  if (due) {
    world_T_camera_ = currentWorldTCamera(out.estimates);
    detectAndAdd(frame, frame_index_ == 0 ? config_.detector.budget_ms : config_.redetect_budget_ms,
                 out);
  }
  ++frame_index_;
  return out;
}

}  // namespace blort::detector
