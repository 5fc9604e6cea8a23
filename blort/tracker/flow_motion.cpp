#include "blort/tracker/flow_motion.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "blort/core/error.h"
#include "blort/gl/renderer.h"

namespace blort {
namespace {

/// camera_T_object turned by so3Exp(omega) about `centre` (camera frame), then moved by t.
Isometry3d applyTwist(const Isometry3d& camera_T_object, const Eigen::Vector3d& centre,
                      const Eigen::Matrix<double, 6, 1>& twist) {
  const Eigen::Matrix3d R = so3Exp(twist.head<3>());
  Isometry3d moved = Isometry3d::Identity();
  moved.linear() = R * camera_T_object.linear();
  moved.translation() = R * (camera_T_object.translation() - centre) + centre + twist.tail<3>();
  return moved;
}

/// d(pixel)/d(twist) of camera-frame point X under a twist about `centre` (FlowMotion::fitPose).
Eigen::Matrix<double, 2, 6> reprojectionJacobian(const Camera& camera, const Eigen::Vector3d& X,
                                                 const Eigen::Vector3d& centre) {
  const double iz = 1.0 / X.z();
  Eigen::Matrix<double, 2, 3> J_projection;
  J_projection << camera.fx() * iz, 0, -camera.fx() * X.x() * iz * iz, 0, camera.fy() * iz,
      -camera.fy() * X.y() * iz * iz;
  Eigen::Matrix<double, 3, 6> J_point;
  J_point << -skew(Eigen::Vector3d(X - centre)), Eigen::Matrix3d::Identity();
  return J_projection * J_point;
}

}  // namespace

FlowFrame makeFlowFrame(const cv::Mat& image, const FlowConfig& config) {
  FlowFrame frame;
  if (image.channels() == 3 && image.depth() == CV_8U)
    cv::cvtColor(image, frame.grey, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 1 && image.depth() == CV_8U)
    frame.grey = image.clone();
  else
    throw Error("flow: frame must be 8-bit grey or BGR");
  // Over the whole frame: pyramids of a crop around the object (its box plus the windows'
  // reach) lost the context of the coarse levels, and the box sequences of blort_eval's
  // regular variant fell from 97.1% to 91.8%.
  cv::buildOpticalFlowPyramid(frame.grey, frame.pyramid,
                              cv::Size(config.window_px, config.window_px), config.pyramid_levels);
  return frame;
}

FlowMotion::FlowMotion(const Mesh& mesh, const Camera& camera, const FlowConfig& config)
    : mesh_(mesh),
      centre_(mesh.boundingCenter().cast<double>()),
      radius_(std::max(1e-4f, mesh.boundingRadius())),
      camera_(camera),
      config_(config) {
  mesh_.texture = cv::Mat();  // only the geometry is needed
  if (config.max_points < 6 || config.window_px < 5 || config.pyramid_levels < 0 ||
      config.min_inliers < 6 || !(config.inlier_px > 0) || !(config.pixel_sigma_px > 0) ||
      !(config.prior_rotation_deg > 0) || !(config.prior_translation_rel > 0) ||
      !(config.max_fb_error_px > 0) ||
      !(config.min_inlier_ratio >= 0 && config.min_inlier_ratio <= 1) ||
      !(config.corner_quality > 0 && config.corner_quality < 1) || config.border_px < 0)
    throw Error("flow: invalid configuration (see FlowConfig)");
}

cv::Mat FlowMotion::silhouetteMask(const Isometry3d& camera_T_object, cv::Rect& roi) const {
  roi = gl::MeshRenderer::projectedBounds(mesh_, camera_, camera_T_object);
  if (roi.width < 8 || roi.height < 8) return cv::Mat();
  std::vector<cv::Point2f> projected(mesh_.vertices.size());
  for (size_t i = 0; i < mesh_.vertices.size(); ++i) {
    const Eigen::Vector3d p = camera_T_object * mesh_.vertices[i].cast<double>();
    if (p.z() <= 1e-4) return cv::Mat();  // straddles the camera plane: no silhouette to trust
    const Eigen::Vector2d uv = camera_.project(p);
    projected[i] = cv::Point2f(float(uv.x()), float(uv.y()));
  }
  cv::Mat mask = cv::Mat::zeros(roi.size(), CV_8U);
  const Eigen::Vector3d eye = camera_T_object.inverse().translation();
  for (size_t t = 0; t < mesh_.triangles.size(); ++t) {
    const auto& tri = mesh_.triangles[t];
    const Eigen::Vector3d a = mesh_.vertices[tri[0]].cast<double>();
    if (mesh_.triangleNormal(t).cast<double>().dot(eye - a) <= 0) continue;  // back face
    cv::Point corners[3];
    for (int k = 0; k < 3; ++k)
      corners[k] = cv::Point(int(std::lround(projected[tri[k]].x - roi.x)),
                             int(std::lround(projected[tri[k]].y - roi.y)));
    cv::fillConvexPoly(mask, corners, 3, cv::Scalar(255));
  }
  if (config_.border_px > 0)
    cv::erode(mask, mask,
              cv::getStructuringElement(
                  cv::MORPH_RECT, cv::Size(2 * config_.border_px + 1, 2 * config_.border_px + 1)));
  return mask;
}

std::optional<Eigen::Vector3d> FlowMotion::backProject(const Isometry3d& camera_T_object,
                                                       const cv::Point2f& pixel) const {
  const Isometry3d object_T_camera = camera_T_object.inverse();
  const Eigen::Vector3d ray_camera((pixel.x - camera_.cx()) / camera_.fx(),
                                   (pixel.y - camera_.cy()) / camera_.fy(), 1.0);
  const auto hit = intersectRay(mesh_, object_T_camera.translation().cast<float>(),
                                (object_T_camera.linear() * ray_camera.normalized()).cast<float>());
  if (!hit) return std::nullopt;
  return hit->point.cast<double>();
}

std::vector<size_t> FlowMotion::rigidConsensus(const std::vector<Eigen::Vector3d>& object_points,
                                               const std::vector<Eigen::Vector2d>& pixels) const {
  std::vector<size_t> all(object_points.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  std::vector<cv::Point3f> object_cv;
  std::vector<cv::Point2f> image_cv;
  for (size_t i = 0; i < object_points.size(); ++i) {
    object_cv.emplace_back(float(object_points[i].x()), float(object_points[i].y()),
                           float(object_points[i].z()));
    image_cv.emplace_back(float(pixels[i].x()), float(pixels[i].y()));
  }
  cv::Mat K;
  cv::eigen2cv(camera_.K(), K);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  // EPnP hypotheses; a degenerate configuration (few, nearly coplanar tracks of a distant
  // object) fails, and then every track goes to the robust fit.
  const bool found =
      cv::solvePnPRansac(object_cv, image_cv, K, cv::noArray(), rvec, tvec, false, 60,
                         float(config_.inlier_px), 0.99, inliers, cv::SOLVEPNP_EPNP);
  if (!found || int(inliers.size()) < config_.min_inliers) return all;
  std::vector<size_t> consensus;
  for (int i : inliers) consensus.push_back(size_t(i));
  return consensus;
}

Isometry3d FlowMotion::fitPose(const std::vector<Eigen::Vector3d>& object_points,
                               const std::vector<Eigen::Vector2d>& pixels,
                               const Isometry3d& predicted, int& inliers,
                               double& information) const {
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  const Eigen::Vector3d centre = predicted * centre_;
  Vector6d prior_information;
  const double sr = config_.prior_rotation_deg * M_PI / 180.0;
  const double st = config_.prior_translation_rel * radius_;
  prior_information << 1 / (sr * sr), 1 / (sr * sr), 1 / (sr * sr), 1 / (st * st), 1 / (st * st),
      1 / (st * st);
  const double pixel_information = 1.0 / (config_.pixel_sigma_px * config_.pixel_sigma_px);
  Vector6d twist = Vector6d::Zero();
  Isometry3d pose = predicted;
  constexpr int kIterations = 10;
  for (int iteration = 0; iteration < kIterations; ++iteration) {
    // Huber weights while the fit may still be far, then Tukey's, which ignore tracks that
    // moved otherwise (an occluder's, the background's).
    const bool redescend = iteration >= 3;
    const double k = redescend ? 2.0 * config_.inlier_px : config_.inlier_px;
    Matrix6d H = prior_information.asDiagonal();
    Vector6d g = prior_information.cwiseProduct(twist);
    for (size_t i = 0; i < object_points.size(); ++i) {
      const Eigen::Vector3d X = pose * object_points[i];
      if (X.z() <= 1e-6) continue;
      const Eigen::Vector2d r = camera_.project(X) - pixels[i];
      const double e = r.norm();
      double w;
      if (redescend)
        w = e < k ? std::pow(1 - (e / k) * (e / k), 2) : 0.0;
      else
        w = e <= k ? 1.0 : k / e;
      if (w <= 0) continue;
      const Eigen::Matrix<double, 2, 6> J =
          reprojectionJacobian(camera_, X, centre + twist.tail<3>());
      H.noalias() += (w * pixel_information) * J.transpose() * J;
      g.noalias() += (w * pixel_information) * J.transpose() * r;
    }
    const Vector6d step = -H.ldlt().solve(g);
    if (!step.allFinite()) break;
    twist += step;
    pose = applyTwist(predicted, centre, twist);
    if (step.head<3>().norm() < 1e-6 && step.tail<3>().norm() < 1e-7) break;
  }
  // Inliers, and the information their reprojections carry at the fit relative to the prior's,
  // in the direction they see least (scaled so that 1 means "as sure as the prior").
  inliers = 0;
  Matrix6d H = Matrix6d::Zero();
  Vector6d prior_sigma;
  prior_sigma << sr, sr, sr, st, st, st;
  for (size_t i = 0; i < object_points.size(); ++i) {
    const Eigen::Vector3d X = pose * object_points[i];
    if (X.z() <= 1e-6 || (camera_.project(X) - pixels[i]).norm() >= config_.inlier_px) continue;
    ++inliers;
    const Eigen::Matrix<double, 2, 6> J =
        reprojectionJacobian(camera_, X, centre + twist.tail<3>()) * prior_sigma.asDiagonal();
    H.noalias() += pixel_information * J.transpose() * J;
  }
  information = Eigen::SelfAdjointEigenSolver<Matrix6d>(H, Eigen::EigenvaluesOnly).eigenvalues()(0);
  return orthonormalized(pose);
}

void FlowMotion::followCorners(const FlowFrame& previous, const FlowFrame& current,
                               const cv::Rect& roi, const cv::Mat& mask,
                               const Isometry3d& previous_camera_T_object,
                               const Isometry3d& predicted_camera_T_object,
                               std::vector<Eigen::Vector3d>& object_points,
                               std::vector<Eigen::Vector2d>& pixels) const {
  // Corners of the object's texture in the previous frame.
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(previous.grey(roi), corners, config_.max_points, config_.corner_quality,
                          config_.min_distance_px, mask);
  std::vector<Eigen::Vector3d> corner_points;
  std::vector<cv::Point2f> from, to;
  for (cv::Point2f c : corners) {
    c += cv::Point2f(float(roi.x), float(roi.y));
    const auto point = backProject(previous_camera_T_object, c);
    if (!point) continue;
    corner_points.push_back(*point);
    from.push_back(c);
    const Eigen::Vector2d guess = camera_.project(predicted_camera_T_object * *point);
    to.emplace_back(float(guess.x()), float(guess.y()));
  }
  if (int(from.size()) < config_.min_inliers) return;

  // Forward from the predicted positions, then back: a track must return to its corner.
  const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
  std::vector<uchar> found, found_back;
  std::vector<float> error;
  const cv::Size window(config_.window_px, config_.window_px);
  cv::calcOpticalFlowPyrLK(previous.pyramid, current.pyramid, from, to, found, error, window,
                           config_.pyramid_levels, stop, cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<cv::Point2f> back = from;
  cv::calcOpticalFlowPyrLK(current.pyramid, previous.pyramid, to, back, found_back, error, window,
                           config_.pyramid_levels, stop, cv::OPTFLOW_USE_INITIAL_FLOW);
  const cv::Rect2f frame_rect(0, 0, float(current.grey.cols), float(current.grey.rows));
  for (size_t i = 0; i < from.size(); ++i) {
    if (!found[i] || !found_back[i] || !frame_rect.contains(to[i])) continue;
    const cv::Point2f d = back[i] - from[i];
    if (d.dot(d) > config_.max_fb_error_px * config_.max_fb_error_px) continue;
    object_points.push_back(corner_points[i]);
    pixels.emplace_back(to[i].x, to[i].y);
  }
}

std::optional<Isometry3d> FlowMotion::measure(const FlowFrame& previous, const FlowFrame& current,
                                              const Isometry3d& previous_camera_T_object,
                                              const Isometry3d& predicted_camera_T_object) {
  last_inliers_ = 0;
  if (previous.pyramid.empty() || current.pyramid.empty() ||
      previous.grey.size() != current.grey.size())
    return std::nullopt;
  cv::Rect roi;
  const cv::Mat mask = silhouetteMask(previous_camera_T_object, roi);
  if (mask.empty() || cv::countNonZero(mask) < 64) return std::nullopt;

  std::vector<Eigen::Vector3d> object_points;
  std::vector<Eigen::Vector2d> pixels;
  followCorners(previous, current, roi, mask, previous_camera_T_object, predicted_camera_T_object,
                object_points, pixels);
  if (int(pixels.size()) < config_.min_inliers) return std::nullopt;

  // The tracks that agree on one rigid motion (RANSAC, unbiased by the prediction: tracks of an
  // occluder that stands still agree with a static prediction), then the MAP fit on them.
  const std::vector<size_t> consensus = rigidConsensus(object_points, pixels);
  std::vector<Eigen::Vector3d> fit_object;
  std::vector<Eigen::Vector2d> fit_image;
  for (size_t i : consensus) {
    fit_object.push_back(object_points[i]);
    fit_image.push_back(pixels[i]);
  }
  int inliers = 0;
  double information = 0;
  const Isometry3d measured =
      fitPose(fit_object, fit_image, predicted_camera_T_object, inliers, information);
  if (information < config_.min_information) return std::nullopt;
  if (inliers < config_.min_inliers ||
      double(inliers) < config_.min_inlier_ratio * double(pixels.size()))
    return std::nullopt;
  if (!isValidTransform(measured) || measured.translation().z() <= 0) return std::nullopt;
  last_inliers_ = inliers;
  return measured;
}

}  // namespace blort
