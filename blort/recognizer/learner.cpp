#include "blort/recognizer/learner.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/gl/renderer.h"
#include "blort/recognizer/mesh_geometry.h"
#include "blort/recognizer/recognizer.h"

namespace blort {
namespace {

constexpr double kDeg = M_PI / 180.0;

/// Unit viewing direction: from the object's bounding centre towards the camera, object frame.
Eigen::Vector3d viewDirection(const Mesh& mesh, const Isometry3d& camera_T_object) {
  const Isometry3d object_T_camera = camera_T_object.inverse();
  return (object_T_camera.translation() - mesh.boundingCenter().cast<double>()).normalized();
}

/// camera_T_object refined by Levenberg-Marquardt from `start` on 2D-3D pairs inside a shrinking
/// reprojection bound (first_bound_px -> 8 px -> 3 px); nullopt with fewer than min_inliers.
std::optional<Isometry3d> refineLocally(const Camera& camera,
                                        const std::vector<cv::Point3d>& object_points,
                                        const std::vector<cv::Point2d>& image_points,
                                        const Isometry3d& start, double first_bound_px,
                                        int min_inliers) {
  if (static_cast<int>(object_points.size()) < min_inliers) return std::nullopt;
  cv::Mat K, R, rvec, tvec;
  cv::eigen2cv(camera.K(), K);
  cv::eigen2cv(Eigen::Matrix3d(start.linear()), R);
  cv::Rodrigues(R, rvec);
  cv::eigen2cv(Eigen::Vector3d(start.translation()), tvec);
  for (const double bound : {first_bound_px, 8.0, 3.0}) {
    std::vector<cv::Point2d> projected;
    cv::projectPoints(object_points, rvec, tvec, K, cv::noArray(), projected);
    std::vector<cv::Point3d> op;
    std::vector<cv::Point2d> ip;
    for (size_t i = 0; i < projected.size(); ++i)
      if (cv::norm(projected[i] - image_points[i]) < bound)
        op.push_back(object_points[i]), ip.push_back(image_points[i]);
    if (static_cast<int>(op.size()) < min_inliers) return std::nullopt;
    cv::solvePnPRefineLM(op, ip, K, cv::noArray(), rvec, tvec);
  }
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  cv::cv2eigen(R, r);
  cv::cv2eigen(tvec, t);
  Isometry3d refined = Isometry3d::Identity();
  refined.linear() = r;
  refined.translation() = t;
  refined = orthonormalized(refined);
  if (!isValidTransform(refined)) return std::nullopt;
  return refined;
}

/// Pairs that camera_T_object reprojects within bound_px.
int countWithin(const Camera& camera, const std::vector<cv::Point3d>& object_points,
                const std::vector<cv::Point2d>& image_points, const Isometry3d& camera_T_object,
                double bound_px) {
  int n = 0;
  for (size_t i = 0; i < object_points.size(); ++i) {
    const Eigen::Vector3d c =
        camera_T_object *
        Eigen::Vector3d(object_points[i].x, object_points[i].y, object_points[i].z);
    if (c.z() <= 0) continue;
    n += (camera.project(c) - Eigen::Vector2d(image_points[i].x, image_points[i].y)).norm() <
         bound_px;
  }
  return n;
}

/// Whether `refined` explains the 2D-3D pairs clearly better than `current` (LearnConfig::
/// verify_min_gain more of them within 3 px). Otherwise the pairs agree with the current pose,
/// and moving it would only trade the tracker's estimate for feature noise along a weakly
/// observed direction (depth, for a few points on one or two faces).
bool explainsClearlyMore(const Camera& camera, const std::vector<cv::Point3d>& object_points,
                         const std::vector<cv::Point2d>& image_points, const Isometry3d& current,
                         const Isometry3d& refined, double min_gain) {
  constexpr double kInlierPx = 3.0;
  const int before = countWithin(camera, object_points, image_points, current, kInlierPx);
  const int after = countWithin(camera, object_points, image_points, refined, kInlierPx);
  return after > min_gain * before;
}

}  // namespace

void LearnConfig::validate() const {
  // The checks name each field by its YAML key; the prefix says which file kind it belongs to.
  const auto check_ranges = [this] {
    features.validate();
    codebook.validate();
    if (!(max_view_angle_deg > 0 && max_view_angle_deg <= 90))
      throw Error("max_view_angle_deg must be in (0, 90]");
    if (silhouette_margin_px < 0) throw Error("silhouette_margin_px must be >= 0");
    if (!(keyframe_min_angle_deg >= 0 && keyframe_min_angle_deg < 180))
      throw Error("keyframe_min_angle_deg must be in [0, 180)");
    if (!(keyframe_min_confidence >= 0 && keyframe_min_confidence <= 1))
      throw Error("keyframe_min_confidence must be in [0, 1]");
    if (!(sharpness_ratio >= 0)) throw Error("sharpness_ratio must be >= 0");
    if (sharpness_window < 1) throw Error("sharpness_window must be >= 1");
    if (adjust_rounds < 0) throw Error("adjust_rounds must be >= 0");
    if (zoom_out_views < 0 || zoom_out_views > 4) throw Error("zoom_out_views must be in 0..4");
    if (!(zoom_out_step > 0.1 && zoom_out_step < 1))
      throw Error("zoom_out_step must be in (0.1, 1)");
    if (!(verify_min_gain >= 1) || !std::isfinite(verify_min_gain))
      throw Error("verify_min_gain must be >= 1");
  };
  try {
    check_ranges();
  } catch (const Error& e) {
    throw Error(std::string("invalid learn config: ") + e.what());
  }
}

ObjectLearner::ObjectLearner(const Camera& camera, const Mesh& mesh, const LearnConfig& config)
    : camera_(camera),
      undistorter_(camera),
      mesh_(mesh),
      config_(config),
      codebook_(config.codebook) {
  config_.validate();
  mesh_.validate();
  if (mesh_.triangles.empty()) throw Error("learn: mesh '" + mesh.name + "' has no triangles");
  zoomed_.descriptors.create(0, 128, CV_32F);
}

double ObjectLearner::angleToNearestKeyframe(const Isometry3d& camera_T_object) const {
  const Eigen::Vector3d d = viewDirection(mesh_, camera_T_object);
  double best = 180.0;
  for (const Keyframe& k : keyframes_) {
    const double c = std::clamp(d.dot(viewDirection(mesh_, k.camera_T_object)), -1.0, 1.0);
    best = std::min(best, std::acos(c) / kDeg);
  }
  return best;
}

int ObjectLearner::addView(const cv::Mat& frame, const Isometry3d& camera_T_object, int frame_index,
                           bool trust_pose) {
  if (frame.empty()) throw Error("learn: empty frame " + std::to_string(frame_index));
  if (!isValidTransform(camera_T_object) || camera_T_object.translation().z() <= 0)
    throw Error("learn: frame " + std::to_string(frame_index) + ": invalid camera_T_object");
  cv::Mat image;
  undistorter_.apply(frame, image);
  cv::Mat mask = projectSilhouette(mesh_, camera_, camera_T_object);
  if (config_.silhouette_margin_px > 0) {
    const int k = 2 * config_.silhouette_margin_px + 1;
    cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  }
  // Detect in the object's box only (SIFT cost grows with the image area), keeping a margin so
  // that the pyramid sees the object's surroundings as in a full-image detection.
  const cv::Rect box = cv::boundingRect(mask);
  if (box.area() == 0) return 0;
  const int pad = 24;
  const cv::Rect roi =
      cv::Rect(box.x - pad, box.y - pad, box.width + 2 * pad, box.height + 2 * pad) &
      cv::Rect(0, 0, image.cols, image.rows);
  ImageFeatures f = detectFeatures(image(roi), config_.features, mask(roi));
  for (auto& k : f.keypoints)
    k.pt += cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y));
  std::optional<Isometry3d> verified = verifyPose(f, camera_T_object);
  if (!verified && trust_pose) verified = camera_T_object;
  if (!verified) return 0;  // the shared features contradict the tracked pose: doubtful view

  if (!verified->isApprox(camera_T_object)) {  // the silhouette moved with the corrected pose
    mask = projectSilhouette(mesh_, camera_, *verified);
    if (config_.silhouette_margin_px > 0) {
      const int k = 2 * config_.silhouette_margin_px + 1;
      cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
    }
  }
  const int view = static_cast<int>(keyframes_.size());
  MappedFeatures batch = mapFeatures(f, mask, *verified, view);
  if (batch.samples.empty()) return 0;
  codebook_.add(batch.descriptors, batch.samples);
  // The zoomed-out features join the codebook only in finish(): verifyPose matches each new
  // keyframe against the codebook so far, and their coarse descriptors there pulled a
  // ground-truth view 2 cm off (Table I box).
  MappedFeatures zoomed = mapFeatures(zoomedOutFeatures(image, mask, roi), mask, *verified, view);
  const int learned = static_cast<int>(batch.samples.size() + zoomed.samples.size());
  zoomed_.descriptors.push_back(zoomed.descriptors);
  zoomed_.samples.insert(zoomed_.samples.end(), zoomed.samples.begin(), zoomed.samples.end());
  keyframes_.push_back(Keyframe{frame_index, *verified, learned});
  return learned;
}

ObjectLearner::MappedFeatures ObjectLearner::mapFeatures(const ImageFeatures& f,
                                                         const cv::Mat& mask,
                                                         const Isometry3d& camera_T_object,
                                                         int view) const {
  const Isometry3d object_T_camera = camera_T_object.inverse();
  const Eigen::Vector3f origin = object_T_camera.translation().cast<float>();
  const Eigen::Matrix3d R = object_T_camera.linear();
  const double min_cos = std::cos(config_.max_view_angle_deg * kDeg);
  MappedFeatures out;
  out.descriptors.create(0, 128, CV_32F);
  for (size_t i = 0; i < f.size(); ++i) {
    const cv::Point2f p = f.keypoints[i].pt;
    const cv::Point pixel(cvRound(p.x), cvRound(p.y));
    if (!pixel.inside(cv::Rect(0, 0, mask.cols, mask.rows)) || !mask.at<uchar>(pixel)) continue;
    const Eigen::Vector3d ray_cam((p.x - camera_.cx()) / camera_.fx(),
                                  (p.y - camera_.cy()) / camera_.fy(), 1.0);
    const Eigen::Vector3f dir = (R * ray_cam).normalized().cast<float>();
    const auto hit = intersectRay(mesh_, origin, dir);
    if (!hit) continue;
    // Frontal enough: -ray . outward normal above cos(max angle) (front face, not grazing).
    if (-dir.dot(mesh_.triangleNormal(hit->triangle)) < min_cos) continue;
    out.descriptors.push_back(f.descriptors.row(static_cast<int>(i)));
    out.samples.push_back(CodebookSample{hit->point, view, Eigen::Vector2f(p.x, p.y)});
  }
  return out;
}

ImageFeatures ObjectLearner::zoomedOutFeatures(const cv::Mat& image, const cv::Mat& mask,
                                               cv::Rect roi) const {
  ImageFeatures out;
  out.descriptors.create(0, 128, CV_32F);
  double scale = 1;
  for (int k = 0; k < config_.zoom_out_views; ++k) {
    scale *= config_.zoom_out_step;
    const cv::Size size(cvRound(roi.width * scale), cvRound(roi.height * scale));
    if (size.width < 16 || size.height < 16) break;  // nothing left to describe
    cv::Mat small_image, small_mask;
    cv::resize(image(roi), small_image, size, 0, 0, cv::INTER_AREA);
    cv::resize(mask(roi), small_mask, size, 0, 0, cv::INTER_NEAREST);
    // The margin again in the small image's pixels: there the descriptor window is as wide.
    if (config_.silhouette_margin_px > 0) {
      const int e = 2 * config_.silhouette_margin_px + 1;
      cv::erode(small_mask, small_mask,
                cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(e, e)));
    }
    ImageFeatures zoomed = detectFeatures(small_image, config_.features, small_mask);
    if (zoomed.size() == 0) continue;
    const float sx = static_cast<float>(roi.width) / size.width;
    const float sy = static_cast<float>(roi.height) / size.height;
    for (cv::KeyPoint& kp : zoomed.keypoints) {
      // Pixel centres: small pixel i covers keyframe pixels [i * s, (i + 1) * s).
      kp.pt = cv::Point2f((kp.pt.x + 0.5f) * sx - 0.5f + static_cast<float>(roi.x),
                          (kp.pt.y + 0.5f) * sy - 0.5f + static_cast<float>(roi.y));
      kp.size *= 0.5f * (sx + sy);
    }
    out.keypoints.insert(out.keypoints.end(), zoomed.keypoints.begin(), zoomed.keypoints.end());
    cv::vconcat(out.descriptors, zoomed.descriptors, out.descriptors);
  }
  return out;
}

std::optional<Isometry3d> ObjectLearner::verifyPose(const ImageFeatures& f,
                                                    const Isometry3d& camera_T_object) const {
  if (!config_.refine_keyframe_pose || codebook_.entryCount() < 2 || f.size() == 0)
    return camera_T_object;
  // Ratio-test matches against the codebook so far; of each match's 3D candidates the one that
  // reprojects closest to the keypoint under the tracked pose, if within the search window.
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_L2).knnMatch(f.descriptors, codebook_.means(), knn, 2);
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  const double search2 = config_.verify_search_px * config_.verify_search_px;
  for (const auto& m : knn) {
    if (m.size() < 2 || !(m[0].distance < 0.8f * m[1].distance)) continue;
    const cv::Point2f p = f.keypoints[m[0].queryIdx].pt;
    double best = search2;
    const Eigen::Vector3f* chosen = nullptr;
    for (const Eigen::Vector3f& X : codebook_.locations(m[0].trainIdx)) {
      const Eigen::Vector3d c = camera_T_object * X.cast<double>();
      if (c.z() <= 0) continue;
      const double e2 = (camera_.project(c) - Eigen::Vector2d(p.x, p.y)).squaredNorm();
      if (e2 < best) best = e2, chosen = &X;
    }
    if (!chosen) continue;
    object_points.emplace_back(chosen->x(), chosen->y(), chosen->z());
    image_points.emplace_back(p.x, p.y);
  }
  const std::optional<Isometry3d> local =
      refineLocally(camera_, object_points, image_points, camera_T_object, config_.verify_search_px,
                    config_.verify_min_inliers);
  if (!local) return camera_T_object;  // too little in common with earlier keyframes (a new side)
  const Isometry3d& refined = *local;
  const double dt = (refined.translation() - camera_T_object.translation()).norm();
  const double dr = rotationDistance(refined, camera_T_object);
  if (dt > config_.verify_max_m || dr > config_.verify_max_deg * kDeg)
    return std::nullopt;  // the shared features contradict the track
  if (!explainsClearlyMore(camera_, object_points, image_points, camera_T_object, refined,
                           config_.verify_min_gain))
    return camera_T_object;  // the shared features agree with the track: nothing to correct
  return refined;
}

void ObjectLearner::adjustKeyframes(Codebook& book, std::vector<Keyframe>& keyframes) const {
  const std::vector<CodebookSample>& samples = book.samples();
  const std::vector<int>& entry = book.assignment();
  std::vector<std::vector<size_t>> members(book.entryCount());
  for (size_t s = 0; s < samples.size(); ++s) members[entry[s]].push_back(s);
  std::vector<Eigen::Vector3f> locations(samples.size());
  for (size_t s = 0; s < samples.size(); ++s) locations[s] = samples[s].location;
  const double min_cos = std::cos(config_.max_view_angle_deg * kDeg);
  for (int round = 0; round < config_.adjust_rounds; ++round) {
    // Each keyframe's pose from the 3D points the *other* keyframes gave its features
    // (same codebook entry, consistent within 5 mm)...
    std::vector<Isometry3d> poses(keyframes.size());
    for (size_t v = 0; v < keyframes.size(); ++v) {
      std::vector<cv::Point3d> object_points;
      std::vector<cv::Point2d> image_points;
      for (size_t s = 0; s < samples.size(); ++s) {
        if (samples[s].view != static_cast<int>(v)) continue;
        Eigen::Vector3f sum = Eigen::Vector3f::Zero();
        std::vector<Eigen::Vector3f> others;
        for (size_t t : members[entry[s]])
          if (samples[t].view != static_cast<int>(v))
            others.push_back(locations[t]), sum += locations[t];
        if (others.empty()) continue;
        const Eigen::Vector3f mean = sum / static_cast<float>(others.size());
        bool consistent = true;
        for (const auto& o : others) consistent = consistent && (o - mean).norm() < 0.005f;
        if (!consistent) continue;
        object_points.emplace_back(mean.x(), mean.y(), mean.z());
        image_points.emplace_back(samples[s].pixel.x(), samples[s].pixel.y());
      }
      const Isometry3d& old = keyframes[v].camera_T_object;
      const auto refined = refineLocally(camera_, object_points, image_points, old, 20.0,
                                         config_.verify_min_inliers);
      poses[v] =
          refined && (refined->translation() - old.translation()).norm() < config_.verify_max_m &&
                  rotationDistance(*refined, old) < config_.verify_max_deg * kDeg &&
                  explainsClearlyMore(camera_, object_points, image_points, old, *refined,
                                      config_.verify_min_gain)
              ? *refined
              : old;
    }
    // ... then every feature's ray cast again from its keyframe's new pose.
    for (size_t v = 0; v < keyframes.size(); ++v) keyframes[v].camera_T_object = poses[v];
    for (size_t s = 0; s < samples.size(); ++s) {
      const Isometry3d object_T_camera = keyframes[samples[s].view].camera_T_object.inverse();
      const Eigen::Vector3d ray((samples[s].pixel.x() - camera_.cx()) / camera_.fx(),
                                (samples[s].pixel.y() - camera_.cy()) / camera_.fy(), 1.0);
      const Eigen::Vector3f dir = (object_T_camera.linear() * ray).normalized().cast<float>();
      const auto hit = intersectRay(mesh_, object_T_camera.translation().cast<float>(), dir);
      if (hit && -dir.dot(mesh_.triangleNormal(hit->triangle)) >= min_cos)
        locations[s] = hit->point;
    }
  }
  book = book.withLocations(locations);
}

ObjectModel ObjectLearner::finish(const std::string& name, const Mesh& mesh,
                                  const std::string& source) const {
  if (mesh.vertices.size() != mesh_.vertices.size() ||
      mesh.triangles.size() != mesh_.triangles.size())
    throw Error("learn: finish() got a mesh with a different geometry");
  ObjectModel object{name, mesh, codebook_, LearningInfo{}};
  // One batch: each Codebook::add re-measures every mode's support over all descriptors.
  object.codebook.add(zoomed_.descriptors, zoomed_.samples);
  object.info.keyframes = keyframes_;
  adjustKeyframes(object.codebook, object.info.keyframes);
  object.mesh.name = name;
  object.info.source = source;
  object.info.image_width = camera_.width();
  object.info.image_height = camera_.height();
  object.info.fx = camera_.fx();
  object.info.fy = camera_.fy();
  object.info.cx = camera_.cx();
  object.info.cy = camera_.cy();
  return object;
}

VideoLearner::VideoLearner(const Camera& camera, const Mesh& mesh,
                           const Isometry3d& initial_camera_T_object,
                           const TrackerConfig& tracker_config, const LearnConfig& config,
                           std::set<int> keyframes)
    : config_(config),
      tracker_(std::make_unique<Tracker>(camera, tracker_config)),
      id_(tracker_->addModel(mesh)),
      // Learn on the tracker's copy: addModel may give an untextured mesh a capture atlas, which
      // changes UVs but never the geometry the features are mapped onto.
      learner_(camera, tracker_->model(id_), config),
      keyframes_(std::move(keyframes)) {
  tracker_->setPose(id_, initial_camera_T_object);
}

VideoLearner::~VideoLearner() = default;

LearnFrameStatus VideoLearner::process(const cv::Mat& frame) {
  LearnFrameStatus status;
  status.frame = frame_++;
  status.estimate = tracker_->track(frame).at(id_);
  const ObjectEstimate& e = status.estimate;
  const bool good = e.quality == Quality::Good && e.state == TrackState::Ok;
  if (good && tracker_->wantsTextureCapture(id_))
    status.texture_captured = tracker_->captureTexture(id_) > 0;

  const cv::Rect box = gl::MeshRenderer::projectedBounds(tracker_->model(id_), tracker_->camera(),
                                                         e.camera_T_object);
  status.sharpness = laplacianVariance(frame, box);
  std::vector<double> recent = sharpness_history_;
  sharpness_history_.push_back(status.sharpness);
  if (static_cast<int>(sharpness_history_.size()) > config_.sharpness_window)
    sharpness_history_.erase(sharpness_history_.begin());

  bool take = false;
  if (!keyframes_.empty()) {
    take = keyframes_.count(status.frame) > 0;
  } else if (good && e.confidence >= config_.keyframe_min_confidence && box.area() > 0) {
    const bool new_view =
        learner_.angleToNearestKeyframe(e.camera_T_object) > config_.keyframe_min_angle_deg;
    bool sharp = true;
    if (!recent.empty()) {
      std::nth_element(recent.begin(), recent.begin() + recent.size() / 2, recent.end());
      sharp = status.sharpness >= config_.sharpness_ratio * recent[recent.size() / 2];
    }
    take = new_view && sharp;
  }
  if (take) {
    status.features_added =
        learner_.addView(frame, e.camera_T_object, status.frame, !keyframes_.empty());
    status.keyframe = status.features_added > 0;
    if (status.keyframe && config_.correct_tracker) {
      const Isometry3d& corrected = learner_.keyframes().back().camera_T_object;
      if (!corrected.isApprox(e.camera_T_object, 1e-9)) tracker_->setPose(id_, corrected);
    }
  }
  return status;
}

ObjectModel VideoLearner::finish(const std::string& name, const std::string& source) const {
  return learner_.finish(name, tracker_->model(id_), source);
}

}  // namespace blort

namespace blort {

Isometry3d viewPose(const Mesh& mesh, double azimuth_deg, double elevation_deg, double roll_deg,
                    double distance_m, const Eigen::Vector2d& centre_offset_m) {
  if (!(distance_m > 0)) throw Error("viewPose: distance must be > 0");
  // Rx(90 deg + elevation) turns the object's z axis to image-up and tilts its top towards the
  // camera; the azimuth spins the object about its own z axis first.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      Eigen::AngleAxisd((90.0 + elevation_deg) * kDeg, Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(azimuth_deg * kDeg, Eigen::Vector3d::UnitZ());
  Isometry3d camera_T_object = Isometry3d::Identity();
  camera_T_object.linear() = R;
  const Eigen::Vector3d centre(centre_offset_m.x(), centre_offset_m.y(), distance_m);
  camera_T_object.translation() = centre - R * mesh.boundingCenter().cast<double>();
  return camera_T_object;
}

std::vector<Isometry3d> turntablePoses(const Mesh& mesh, double distance_m, int around,
                                       const std::vector<double>& elevations_deg, bool top_bottom) {
  if (around < 1) throw Error("turntablePoses: around must be >= 1");
  std::vector<Isometry3d> poses;
  for (double elevation : elevations_deg)
    for (int k = 0; k < around; ++k)
      poses.push_back(viewPose(mesh, 360.0 * k / around, elevation, 0, distance_m));
  if (top_bottom) {
    poses.push_back(viewPose(mesh, 0, 90, 0, distance_m));
    poses.push_back(viewPose(mesh, 0, -90, 0, distance_m));
  }
  return poses;
}

}  // namespace blort
