#include "blort/recognizer/outline_alignment.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/recognizer/features.h"

namespace blort {
namespace {
/// Folds sharper than 30 deg count as creases (a box's 90 deg; not a cylinder's facets).
const float kCreaseCos = static_cast<float>(std::cos(30 * M_PI / 180));
/// Fewer anchors than this leave the translation to the outline as well.
constexpr size_t kMinAnchorsForTranslation = 6;
/// Pattern-search rounds per step size (each tries every parameter both ways).
constexpr int kMaxRoundsPerStep = 40;
}  // namespace

void OutlineAlignmentConfig::validate() const {
  if (!(min_truncation_px > 0 && truncation_px >= min_truncation_px))
    throw Error("need outline_truncation_px >= outline_min_truncation_px > 0");
  if (!(anchor_truncation_px > 0)) throw Error("outline_anchor_truncation_px must be > 0");
  if (!(outline_weight > 0)) throw Error("outline_weight must be > 0");
  if (!(sample_spacing_px >= 0.5)) throw Error("outline_sample_spacing_px must be >= 0.5");
  if (!(final_step_px > 0 && initial_step_px >= final_step_px))
    throw Error("need outline_initial_step_px >= outline_final_step_px > 0");
}

/// Per orientation bin, the distance (pixels) from each pixel of a region of interest to the
/// nearest edgel whose bin is that one or a neighbour (orientation within ~34 deg).
struct OutlineAligner::DistanceMaps {
  cv::Rect roi;
  std::array<cv::Mat, kEdgeOrientationBins> distance;  // CV_32F, roi size

  DistanceMaps(const cv::Mat& edgels, cv::Rect region) : roi(region) {
    const cv::Mat bits = edgels(roi);
    cv::Mat free_of_edgels;
    for (int b = 0; b < kEdgeOrientationBins; ++b) {
      const int n = kEdgeOrientationBins;
      const int near = (1 << b) | (1 << ((b + 1) % n)) | (1 << ((b + n - 1) % n));
      cv::Mat on;
      cv::bitwise_and(bits, cv::Scalar(near), on);
      cv::compare(on, 0, free_of_edgels, cv::CMP_EQ);  // distanceTransform measures to zeros
      cv::distanceTransform(free_of_edgels, distance[b], cv::DIST_L2, cv::DIST_MASK_PRECISE);
    }
  }

  /// Bilinear distance at image position (u, v) in bin b; +inf outside the region.
  double at(int b, double u, double v) const {
    const double x = u - roi.x, y = v - roi.y;
    if (!(x >= 0 && y >= 0 && x < roi.width - 1 && y < roi.height - 1))
      return std::numeric_limits<double>::infinity();
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const double fx = x - x0, fy = y - y0;
    const cv::Mat& d = distance[b];
    const float* r0 = d.ptr<float>(y0);
    const float* r1 = d.ptr<float>(y0 + 1);
    return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) +
           fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
  }
};

OutlineAligner::OutlineAligner(const Camera& camera, const Mesh& mesh,
                               const OutlineAlignmentConfig& config)
    : camera_(camera),
      config_(config),
      // Every edge between two faces (a cylinder's facets meet at a few degrees): which of them
      // lie on the contour depends on the pose.
      edges_(creaseEdges(mesh, 0.1 * M_PI / 180)),
      centre_(mesh.boundingCenter().cast<double>()),
      radius_(mesh.boundingRadius()) {
  config_.validate();
}

double OutlineAligner::cost(const DistanceMaps& maps, const Isometry3d& camera_T_object,
                            const std::vector<AnchorPoint>& anchors, double truncation_px,
                            int* samples, double* outline_sq) const {
  const double tau2 = truncation_px * truncation_px;
  const Eigen::Matrix3d R = camera_T_object.linear();
  double outline = 0;
  int count = 0;
  for (const GeometryEdge& e : edges_) {
    const Eigen::Vector3d a = camera_T_object * e.a.cast<double>();
    const Eigen::Vector3d b = camera_T_object * e.b.cast<double>();
    if (a.z() <= 1e-3 || b.z() <= 1e-3) continue;
    const Eigen::Vector3d mid = 0.5 * (a + b);
    const bool left_front = (R * e.normal_left.cast<double>()).dot(mid) < 0;
    const bool right_front = (R * e.normal_right.cast<double>()).dot(mid) < 0;
    const bool boundary = e.normal_left == e.normal_right;
    const bool contour = boundary ? left_front : left_front != right_front;
    // A fold between two visible faces shows as a shading (or print) step as well.
    const bool crease = config_.use_creases && left_front && right_front &&
                        e.normal_left.dot(e.normal_right) < kCreaseCos;
    if (!contour && !crease) continue;
    const Eigen::Vector2d pa = camera_.project(a), pb = camera_.project(b);
    const Eigen::Vector2d along = pb - pa;
    const double length = along.norm();
    if (!(length > 0.5)) continue;
    // The image gradient across an outline runs along the outline's normal.
    const int bin = orientationBin(static_cast<float>(-along.y()), static_cast<float>(along.x()));
    const int n = std::max(1, static_cast<int>(length / config_.sample_spacing_px));
    for (int k = 0; k < n; ++k) {
      const double t = (k + 0.5) / n;
      const Eigen::Vector2d p = camera_.project(a + t * (b - a));
      const double d = maps.at(bin, p.x(), p.y());
      outline += std::min(d * d, tau2);
      ++count;
    }
  }
  const double anchor_tau2 = config_.anchor_truncation_px * config_.anchor_truncation_px;
  double anchored = 0;
  for (const AnchorPoint& anchor : anchors) {
    const Eigen::Vector3d q = camera_T_object * anchor.point;
    const double r2 =
        q.z() > 1e-3 ? (camera_.project(q) - anchor.pixel).squaredNorm() : anchor_tau2;
    anchored += std::min(r2, anchor_tau2);
  }
  if (samples) *samples = count;
  if (outline_sq) *outline_sq = outline;
  // No visible contour at all is no alignment: as bad as every sample missing.
  return (count > 0 ? config_.outline_weight * outline : 1e12) + anchored;
}

Isometry3d OutlineAligner::anchoredTranslation(const Isometry3d& camera_T_object,
                                               const std::vector<AnchorPoint>& anchors) const {
  // Gauss-Newton on the translation alone, over the anchors within the truncation bound
  // (re-selected each round): three unknowns, so a few rounds converge.
  const double bound2 = config_.anchor_truncation_px * config_.anchor_truncation_px;
  Isometry3d T = camera_T_object;
  for (int round = 0; round < 4; ++round) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    int used = 0;
    for (const AnchorPoint& anchor : anchors) {
      const Eigen::Vector3d q = T * anchor.point;
      if (q.z() <= 1e-3) continue;
      const Eigen::Vector2d r = camera_.project(q) - anchor.pixel;
      if (r.squaredNorm() > bound2) continue;
      Eigen::Matrix<double, 2, 3> J;
      J << camera_.fx() / q.z(), 0, -camera_.fx() * q.x() / (q.z() * q.z()), 0,
          camera_.fy() / q.z(), -camera_.fy() * q.y() / (q.z() * q.z());
      JtJ += J.transpose() * J;
      Jtr += J.transpose() * r;
      ++used;
    }
    if (used < 3) break;
    const Eigen::Vector3d step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    T.translation() += step;
    if (step.norm() < 1e-6) break;
  }
  return T;
}

Isometry3d OutlineAligner::moved(const Isometry3d& camera_T_object, int parameter, double step,
                                 double radius_px) const {
  const Eigen::Vector3d c = camera_T_object * centre_;
  Isometry3d D = Isometry3d::Identity();
  if (parameter < 3) {  // rotation about the object's centre
    Eigen::Vector3d axis = Eigen::Vector3d::Zero();
    axis[parameter] = 1;
    D.linear() = Eigen::AngleAxisd(step / radius_px, axis).toRotationMatrix();
    D.translation() = c - D.linear() * c;
  } else {
    const int k = parameter - 3;
    const double f = 0.5 * (camera_.fx() + camera_.fy());
    D.translation()[k] = step * c.z() / (k < 2 ? f : radius_px);
  }
  return D * camera_T_object;
}

double OutlineAligner::truncationAt(double step_px) const {
  return std::clamp(1.5 * step_px, config_.min_truncation_px, config_.truncation_px);
}

Isometry3d OutlineAligner::descend(const DistanceMaps& maps, const Isometry3d& start,
                                   const std::vector<AnchorPoint>& anchors,
                                   double radius_px) const {
  const bool anchored_translation =
      config_.translation_from_anchors && anchors.size() >= kMinAnchorsForTranslation;
  const int parameters = anchored_translation ? 3 : 6;
  Isometry3d current = start;
  for (double step = config_.initial_step_px; step >= config_.final_step_px; step *= 0.5) {
    const double tau = truncationAt(step);
    double best = cost(maps, current, anchors, tau, nullptr, nullptr);
    for (int round = 0; round < kMaxRoundsPerStep; ++round) {
      Isometry3d round_best = current;
      double round_cost = best;
      for (int parameter = 0; parameter < parameters; ++parameter)
        for (double sign : {-1.0, 1.0}) {
          Isometry3d T = moved(current, parameter, sign * step, radius_px);
          if (anchored_translation) T = anchoredTranslation(T, anchors);
          const double c = cost(maps, T, anchors, tau, nullptr, nullptr);
          if (c < round_cost) round_cost = c, round_best = T;
        }
      if (!(round_cost < best - 1e-9)) break;
      best = round_cost;
      current = round_best;
    }
  }
  return current;
}

OutlineAligner::Result OutlineAligner::align(const cv::Mat& edgels,
                                             const Isometry3d& camera_T_object,
                                             const std::vector<AnchorPoint>& anchors) const {
  if (edgels.type() != CV_8U || edgels.cols != camera_.width() || edgels.rows != camera_.height())
    throw Error("OutlineAligner: edgels must be CV_8U of the camera's size");
  if (!isValidTransform(camera_T_object)) throw Error("OutlineAligner: invalid start pose");
  const Eigen::Vector3d centre = camera_T_object * centre_;
  Result result;
  result.camera_T_object = camera_T_object;
  if (centre.z() <= radius_) return result;  // the camera is inside the object's sphere
  const double f = 0.5 * (camera_.fx() + camera_.fy());
  const double radius_px = std::max(4.0, f * radius_ / centre.z());
  // The distance maps cover the object's projected sphere, widened by what the search may move.
  const double reach = radius_px + config_.truncation_px + 16 * config_.initial_step_px;
  const Eigen::Vector2d c = camera_.project(centre);
  cv::Rect roi(static_cast<int>(c.x() - reach), static_cast<int>(c.y() - reach),
               static_cast<int>(2 * reach), static_cast<int>(2 * reach));
  roi &= cv::Rect(0, 0, camera_.width(), camera_.height());
  if (roi.width < 3 || roi.height < 3) return result;
  const DistanceMaps maps(edgels, roi);

  const double tau = truncationAt(config_.final_step_px);
  double outline_sq = 0;
  result.start_cost = cost(maps, camera_T_object, anchors, tau, nullptr, nullptr);
  result.camera_T_object = descend(maps, camera_T_object, anchors, radius_px);
  result.cost =
      cost(maps, result.camera_T_object, anchors, tau, &result.outline_samples, &outline_sq);
  if (!(result.cost < result.start_cost)) {  // the coarse levels wandered off: keep the start
    result.camera_T_object = camera_T_object;
    result.cost = cost(maps, camera_T_object, anchors, tau, &result.outline_samples, &outline_sq);
  }
  result.outline_rms_px =
      result.outline_samples > 0 ? std::sqrt(outline_sq / result.outline_samples) : 0.0;
  return result;
}

}  // namespace blort
