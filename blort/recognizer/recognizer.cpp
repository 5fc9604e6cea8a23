#include "blort/recognizer/recognizer.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "blort/core/error.h"
#include "blort/recognizer/mesh_geometry.h"

namespace blort {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// One image feature that matched a codebook entry, with the entry's 3D candidates.
struct Match {
  int keypoint = 0;
  Eigen::Vector2d pixel;
  std::vector<Eigen::Vector3d> candidates;  // object frame
};

/// A pose hypothesis and, per match, the index of its inlying candidate (-1: outlier).
struct Hypothesis {
  Isometry3d camera_T_object = Isometry3d::Identity();
  int inliers = 0;
  double cost = 0;  // truncated squared reprojection error summed over all matches (pixels^2)
  std::vector<int> chosen;
};

Isometry3d toIsometry(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  cv::cv2eigen(R, r);
  cv::cv2eigen(tvec.reshape(1, 3), t);
  Isometry3d out = Isometry3d::Identity();
  out.linear() = r;
  out.translation() = t;
  return out;
}

}  // namespace

void RecognizerConfig::validate() const {
  features.validate();
  if (matcher != "flann" && matcher != "brute")
    throw Error("recognizer.matcher must be 'flann' or 'brute', not '" + matcher + "'");
  if (!(ratio > 0 && ratio <= 1)) throw Error("recognizer.ratio must be in (0, 1]");
  if (flann_trees < 1 || flann_checks < 1)
    throw Error("recognizer.flann_trees/checks must be >= 1");
  if (max_candidates < 1) throw Error("recognizer.max_candidates must be >= 1");
  if (!(inlier_px > 0)) throw Error("recognizer.inlier_px must be > 0");
  if (!(eta0 > 0 && eta0 < 1)) throw Error("recognizer.eta0 must be in (0, 1)");
  if (max_iterations < 1) throw Error("recognizer.max_iterations must be >= 1");
  if (min_inliers < 4) throw Error("recognizer.min_inliers must be >= 4");
  if (!(min_confidence >= 0 && min_confidence <= 1))
    throw Error("recognizer.min_confidence must be in [0, 1]");
  if (max_instances < 1) throw Error("recognizer.max_instances must be >= 1");
  if (!(max_overlap >= 0 && max_overlap <= 1))
    throw Error("recognizer.max_overlap must be in [0, 1]");
}

/// A recognisable object: geometry for the silhouette, entries for matching.
struct KnownObject {
  std::string name;
  Mesh mesh;
  cv::Mat means;
  std::vector<std::vector<Eigen::Vector3d>> locations;
  std::unique_ptr<cv::flann::Index> index;
};

struct Recognizer::Impl {
  Camera camera;
  RecognizerConfig config;
  Undistorter undistorter;
  std::vector<std::unique_ptr<KnownObject>> objects;
  RecognitionTimes times;
  std::mt19937 rng;

  Impl(const Camera& cam, const RecognizerConfig& cfg)
      : camera(cam), config(cfg), undistorter(cam), rng(cfg.seed) {
    config.validate();
  }

  /// Whether two entries hold a common surface point (locations within kSamePointM).
  static bool sharePoint(const std::vector<Eigen::Vector3d>& a,
                         const std::vector<Eigen::Vector3d>& b) {
    constexpr double kSamePointM = 0.004;
    for (const Eigen::Vector3d& p : a)
      for (const Eigen::Vector3d& q : b)
        if ((p - q).squaredNorm() < kSamePointM * kSamePointM) return true;
    return false;
  }

  /// Ratio-test matches of the image features against one object's entries (the second
  /// neighbour as set by RecognizerConfig::ratio_to_other_point).
  std::vector<Match> match(const ImageFeatures& features, const KnownObject& object,
                           const std::vector<bool>& available) const {
    std::vector<Match> out;
    if (features.size() == 0 || object.means.rows < 2) return out;
    const int neighbours = config.ratio_to_other_point ? std::min(6, object.means.rows) : 2;
    cv::Mat indices, dists;
    if (config.matcher == "flann") {
      object.index->knnSearch(features.descriptors, indices, dists, neighbours,
                              cv::flann::SearchParams(config.flann_checks));
    } else {
      std::vector<std::vector<cv::DMatch>> knn;
      cv::BFMatcher(cv::NORM_L2).knnMatch(features.descriptors, object.means, knn, neighbours);
      indices.create(static_cast<int>(knn.size()), neighbours, CV_32S);
      dists.create(static_cast<int>(knn.size()), neighbours, CV_32F);
      for (size_t i = 0; i < knn.size(); ++i)
        for (int k = 0; k < neighbours; ++k) {
          indices.at<int>(static_cast<int>(i), k) = knn[i][k].trainIdx;
          dists.at<float>(static_cast<int>(i), k) = knn[i][k].distance * knn[i][k].distance;
        }
    }
    const float ratio2 = static_cast<float>(config.ratio * config.ratio);
    for (int i = 0; i < indices.rows; ++i) {
      if (!available[i]) continue;
      const int best = indices.at<int>(i, 0);
      if (best < 0) continue;
      int second = 1;
      while (config.ratio_to_other_point && second + 1 < neighbours &&
             indices.at<int>(i, second) >= 0 &&
             sharePoint(object.locations[best], object.locations[indices.at<int>(i, second)]))
        ++second;
      if (!(dists.at<float>(i, 0) < ratio2 * dists.at<float>(i, second))) continue;
      Match m;
      m.keypoint = i;
      m.pixel = Eigen::Vector2d(features.keypoints[i].pt.x, features.keypoints[i].pt.y);
      const auto& locs = object.locations[best];
      m.candidates.assign(locs.begin(),
                          locs.begin() + std::min<size_t>(locs.size(), config.max_candidates));
      out.push_back(std::move(m));
    }
    return out;
  }

  /// Scores a pose MSAC-style: each match costs its smallest squared reprojection error over its
  /// candidates, truncated at inlier_px^2; matches under the bound are inliers (closest candidate
  /// chosen). The truncated cost, unlike a plain inlier count, prefers the exact pose over a
  /// nearly-as-consistent one, e.g. the mirrored tilt of a single planar face.
  Hypothesis score(const std::vector<Match>& matches, const Isometry3d& camera_T_object) const {
    Hypothesis h;
    h.camera_T_object = camera_T_object;
    h.chosen.assign(matches.size(), -1);
    const double bound2 = config.inlier_px * config.inlier_px;
    for (size_t i = 0; i < matches.size(); ++i) {
      double best = bound2;
      for (size_t c = 0; c < matches[i].candidates.size(); ++c) {
        const Eigen::Vector3d p = camera_T_object * matches[i].candidates[c];
        if (p.z() <= 0) continue;
        const double e2 = (camera.project(p) - matches[i].pixel).squaredNorm();
        if (e2 < best) {
          best = e2;
          h.chosen[i] = static_cast<int>(c);
        }
      }
      h.inliers += h.chosen[i] >= 0;
      h.cost += best;
    }
    return h;
  }

  /// Probability that one random (feature, candidate) draw is a correct pair under h.
  static double drawInlierProbability(const std::vector<Match>& matches, const Hypothesis& h) {
    double p = 0;
    for (size_t i = 0; i < matches.size(); ++i)
      if (h.chosen[i] >= 0) p += 1.0 / matches[i].candidates.size();
    return p / matches.size();
  }

  /// RANSAC over P3P (AP3P) minimal samples with the adaptive iteration count of BLORT §V:
  /// after each improvement the number of iterations needed to draw one all-inlier sample with
  /// probability 1 - eta0 is recomputed from the best hypothesis' inlier ratio. Returns the best
  /// hypotheses (lowest cost first) that differ by more than 2 deg, for refinement.
  std::vector<Hypothesis> ransac(const std::vector<Match>& matches, int& iterations) {
    std::vector<Hypothesis> best;  // at most kKeep, sorted by cost
    constexpr size_t kKeep = 4;
    iterations = 0;
    const int n = static_cast<int>(matches.size());
    if (n < 4) return best;
    cv::Mat K;
    cv::eigen2cv(camera.K(), K);
    std::uniform_int_distribution<int> pick(0, n - 1);
    double needed = config.max_iterations;
    const double log_eta = std::log(config.eta0);
    while (iterations < config.max_iterations && iterations < needed) {
      ++iterations;
      int idx[3] = {pick(rng), pick(rng), pick(rng)};
      if (idx[0] == idx[1] || idx[0] == idx[2] || idx[1] == idx[2]) continue;
      std::vector<cv::Point3f> object_points;
      std::vector<cv::Point2f> image_points;
      for (int k : idx) {
        const Match& m = matches[k];
        const Eigen::Vector3d& X =
            m.candidates[std::uniform_int_distribution<size_t>(0, m.candidates.size() - 1)(rng)];
        object_points.emplace_back(static_cast<float>(X.x()), static_cast<float>(X.y()),
                                   static_cast<float>(X.z()));
        image_points.emplace_back(static_cast<float>(m.pixel.x()), static_cast<float>(m.pixel.y()));
      }
      if (cv::norm(image_points[0] - image_points[1]) < 2 ||
          cv::norm(image_points[0] - image_points[2]) < 2 ||
          cv::norm(image_points[1] - image_points[2]) < 2)
        continue;
      std::vector<cv::Mat> rvecs, tvecs;
      int solutions = 0;
      try {
        solutions = cv::solveP3P(object_points, image_points, K, cv::noArray(), rvecs, tvecs,
                                 cv::SOLVEPNP_AP3P);
      } catch (const cv::Exception&) {
        continue;  // degenerate sample (collinear points)
      }
      for (int s = 0; s < solutions; ++s) {
        const Isometry3d pose = toIsometry(rvecs[s], tvecs[s]);
        if (!pose.matrix().allFinite()) continue;
        Hypothesis h = score(matches, pose);
        if (h.inliers < 4 || (best.size() == kKeep && h.cost >= best.back().cost)) continue;
        const bool improved = best.empty() || h.cost < best.front().cost;
        keepDistinct(best, std::move(h), kKeep);
        if (!improved) continue;
        const double w = drawInlierProbability(matches, best.front());
        const double miss = 1.0 - w * w * w;
        needed = miss <= 1e-12 ? 1 : (miss >= 1 ? config.max_iterations : log_eta / std::log(miss));
      }
    }
    return best;
  }

  /// Inserts h into the cost-sorted list unless a cheaper entry has nearly the same rotation.
  static void keepDistinct(std::vector<Hypothesis>& list, Hypothesis h, size_t keep) {
    for (auto it = list.begin(); it != list.end(); ++it) {
      if (rotationDistance(it->camera_T_object, h.camera_T_object) > 2 * M_PI / 180) continue;
      if (it->cost <= h.cost) return;
      list.erase(it);
      break;
    }
    auto at = std::find_if(list.begin(), list.end(),
                           [&](const Hypothesis& o) { return o.cost > h.cost; });
    list.insert(at, std::move(h));
    if (list.size() > keep) list.pop_back();
  }

  /// The other pose of a planar inlier set (IPPE's two solutions) when the inliers are coplanar.
  std::vector<Isometry3d> planarAlternatives(const std::vector<Match>& matches,
                                             const Hypothesis& h) const {
    std::vector<cv::Point3d> object_points;
    std::vector<cv::Point2d> image_points;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < matches.size(); ++i) {
      if (h.chosen[i] < 0) continue;
      const Eigen::Vector3d& X = matches[i].candidates[h.chosen[i]];
      object_points.emplace_back(X.x(), X.y(), X.z());
      image_points.emplace_back(matches[i].pixel.x(), matches[i].pixel.y());
      mean += X;
    }
    if (object_points.size() < 4) return {};
    mean /= static_cast<double>(object_points.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const auto& p : object_points) {
      const Eigen::Vector3d d = Eigen::Vector3d(p.x, p.y, p.z) - mean;
      scatter += d * d.transpose();
    }
    const Eigen::Vector3d ev =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues();
    if (ev(0) > 1e-6 * ev(2)) return {};  // not coplanar (thickness above 0.1% of the extent)
    cv::Mat K;
    cv::eigen2cv(camera.K(), K);
    std::vector<cv::Mat> rvecs, tvecs;
    try {
      cv::solvePnPGeneric(object_points, image_points, K, cv::noArray(), rvecs, tvecs, false,
                          cv::SOLVEPNP_IPPE);
    } catch (const cv::Exception&) {
      return {};
    }
    std::vector<Isometry3d> out;
    for (size_t s = 0; s < rvecs.size(); ++s) out.push_back(toIsometry(rvecs[s], tvecs[s]));
    return out;
  }

  /// Least-squares refinement (Levenberg-Marquardt) on the inliers, re-scored; twice, so that
  /// matches that become consistent at the better pose join.
  Hypothesis refine(const std::vector<Match>& matches, Hypothesis h) const {
    cv::Mat K;
    cv::eigen2cv(camera.K(), K);
    for (int round = 0; round < 3 && h.inliers >= 4; ++round) {
      std::vector<cv::Point3d> object_points;
      std::vector<cv::Point2d> image_points;
      for (size_t i = 0; i < matches.size(); ++i) {
        if (h.chosen[i] < 0) continue;
        const Eigen::Vector3d& X = matches[i].candidates[h.chosen[i]];
        object_points.emplace_back(X.x(), X.y(), X.z());
        image_points.emplace_back(matches[i].pixel.x(), matches[i].pixel.y());
      }
      cv::Mat R, rvec, tvec;
      cv::eigen2cv(Eigen::Matrix3d(h.camera_T_object.linear()), R);
      cv::Rodrigues(R, rvec);
      cv::eigen2cv(Eigen::Vector3d(h.camera_T_object.translation()), tvec);
      cv::solvePnPRefineLM(object_points, image_points, K, cv::noArray(), rvec, tvec);
      const Isometry3d pose = toIsometry(rvec, tvec);
      if (!pose.matrix().allFinite()) break;
      Hypothesis refined = score(matches, orthonormalized(pose));
      if (refined.cost >= h.cost) break;
      h = std::move(refined);
    }
    return h;
  }

  /// Share of the pose's projected outline (silhouette boundary pixels) that lies on image
  /// edges: a wrong pose that explains the same features draws its outline across the object
  /// or the background.
  double outlineSupport(const KnownObject& object, const Isometry3d& camera_T_object,
                        const cv::Mat& edges) const {
    const cv::Mat silhouette = projectSilhouette(object.mesh, camera, camera_T_object);
    cv::Mat inner, outline, supported;
    cv::erode(silhouette, inner, cv::Mat());
    cv::subtract(silhouette, inner, outline);
    const int total = cv::countNonZero(outline);
    if (total == 0) return 0;
    cv::bitwise_and(outline, edges, supported);
    return static_cast<double>(cv::countNonZero(supported)) / total;
  }

  /// The cheapest refined hypothesis, unless one costing at most kTieCost times as much has an
  /// outline clearly better supported by image edges (by more than kSupportMargin). The planar
  /// twin of a single face (or a nearly planar inlier set seen from afar) reprojects its
  /// inliers as well as the true pose, so the reprojection cost alone decides such ties by
  /// noise (observed: 1552 vs 1558 px^2 for poses 30 deg apart, outline support 0.58 vs 0.91).
  /// The margin is there because printed texture also lies on the edge map: supports within a
  /// few percent say nothing.
  Hypothesis chooseAmongTies(std::vector<Hypothesis> refined, const KnownObject& object,
                             const cv::Mat& edges) const {
    constexpr double kTieCost = 1.15, kSupportMargin = 0.15;
    std::sort(refined.begin(), refined.end(),
              [](const Hypothesis& a, const Hypothesis& b) { return a.cost < b.cost; });
    if (edges.empty() || edges.size() != cv::Size(camera.width(), camera.height()))
      return std::move(refined.front());
    size_t best = 0;
    double best_support = outlineSupport(object, refined.front().camera_T_object, edges);
    for (size_t i = 1; i < refined.size(); ++i) {
      if (refined[i].cost > kTieCost * refined.front().cost) break;
      bool duplicate = false;
      for (size_t j = 0; j < i && !duplicate; ++j)
        duplicate =
            rotationDistance(refined[i].camera_T_object, refined[j].camera_T_object) < M_PI / 180 &&
            (refined[i].camera_T_object.translation() - refined[j].camera_T_object.translation())
                    .norm() < 1e-3;
      if (duplicate) continue;
      const double support = outlineSupport(object, refined[i].camera_T_object, edges);
      if (support > best_support + kSupportMargin) {
        best_support = support;
        best = i;
      }
    }
    return std::move(refined[best]);
  }

  /// Keeps, among detections of different objects whose silhouettes overlap by more than
  /// config.max_overlap of the smaller one, the one with more inliers; order is preserved.
  std::vector<Detection> dropOverlapping(std::vector<Detection> detections) const {
    if (config.max_overlap >= 1 || detections.size() < 2) return detections;
    std::vector<cv::Mat> silhouettes;
    std::vector<double> areas;
    for (const Detection& d : detections) {
      silhouettes.push_back(
          projectSilhouette(objects.at(d.object)->mesh, camera, d.camera_T_object));
      areas.push_back(cv::countNonZero(silhouettes.back()));
    }
    std::vector<size_t> by_strength(detections.size());
    for (size_t i = 0; i < by_strength.size(); ++i) by_strength[i] = i;
    std::stable_sort(by_strength.begin(), by_strength.end(), [&](size_t a, size_t b) {
      return detections[a].inliers > detections[b].inliers;
    });
    std::vector<bool> keep(detections.size(), true);
    cv::Mat common;
    for (size_t rank = 0; rank < by_strength.size(); ++rank) {
      const size_t weak = by_strength[rank];
      for (size_t r = 0; r < rank && keep[weak]; ++r) {
        const size_t strong = by_strength[r];
        if (!keep[strong] || detections[strong].object == detections[weak].object) continue;
        cv::bitwise_and(silhouettes[weak], silhouettes[strong], common);
        const double smaller = std::min(areas[weak], areas[strong]);
        if (smaller > 0 && cv::countNonZero(common) > config.max_overlap * smaller)
          keep[weak] = false;
      }
    }
    std::vector<Detection> out;
    for (size_t i = 0; i < detections.size(); ++i)
      if (keep[i]) out.push_back(std::move(detections[i]));
    return out;
  }

  std::vector<Detection> recognizeObject(const ImageFeatures& features, int id) {
    const KnownObject& object = *objects.at(id);
    std::vector<Detection> out;
    std::vector<bool> available(features.size(), true);
    for (int instance = 0; instance < config.max_instances; ++instance) {
      const std::vector<Match> matches = match(features, object, available);
      int iterations = 0;
      const std::vector<Hypothesis> hypotheses = ransac(matches, iterations);
      if (hypotheses.empty() || hypotheses.front().inliers < config.min_inliers) break;
      // Refine the best few distinct hypotheses and the planar twin of each; keep the cheapest,
      // or among near-ties the one whose outline the image's edges support best.
      std::vector<Hypothesis> refined;
      for (const Hypothesis& start : hypotheses) {
        std::vector<Hypothesis> starts{start};
        for (const Isometry3d& alt : planarAlternatives(matches, start))
          if (alt.matrix().allFinite() && alt.translation().z() > 0)
            starts.push_back(score(matches, orthonormalized(alt)));
        for (Hypothesis& s : starts)
          if (s.inliers >= 4) refined.push_back(refine(matches, std::move(s)));
      }
      if (refined.empty()) break;
      Hypothesis h = chooseAmongTies(std::move(refined), object, features.edges);
      if (h.inliers < config.min_inliers) break;
      if (h.camera_T_object.translation().z() <= 0) break;
      const cv::Mat silhouette = projectSilhouette(object.mesh, camera, h.camera_T_object);
      Detection d;
      d.object = id;
      d.name = object.name;
      d.camera_T_object = h.camera_T_object;
      d.inliers = h.inliers;
      d.matches = static_cast<int>(matches.size());
      d.iterations = iterations;
      for (size_t k = 0; k < features.size(); ++k) {
        const cv::Point p(cvRound(features.keypoints[k].pt.x), cvRound(features.keypoints[k].pt.y));
        if (p.inside(cv::Rect(0, 0, silhouette.cols, silhouette.rows)) && silhouette.at<uchar>(p)) {
          ++d.detected;
          available[k] = false;  // a further instance must be elsewhere in the image
        }
      }
      for (size_t i = 0; i < matches.size(); ++i)
        if (h.chosen[i] >= 0) available[matches[i].keypoint] = false;
      d.confidence =
          d.detected > 0 ? std::min(1.0, static_cast<double>(d.inliers) / d.detected) : 0.0;
      if (d.confidence < config.min_confidence) break;
      out.push_back(d);
    }
    return out;
  }
};

Recognizer::Recognizer(const Camera& camera, const RecognizerConfig& config)
    : impl_(std::make_unique<Impl>(camera, config)) {}
Recognizer::~Recognizer() = default;

int Recognizer::addObject(const ObjectModel& object) {
  auto known = std::make_unique<KnownObject>();
  known->name = object.name;
  known->mesh = object.mesh;
  known->means = object.codebook.means().clone();
  if (known->means.rows < 2)
    throw Error("object '" + object.name + "': codebook has fewer than 2 entries");
  for (size_t e = 0; e < object.codebook.entryCount(); ++e) {
    std::vector<Eigen::Vector3d> locs;
    for (const auto& p : object.codebook.locations(e)) locs.push_back(p.cast<double>());
    known->locations.push_back(std::move(locs));
  }
  if (impl_->config.matcher == "flann")
    known->index = std::make_unique<cv::flann::Index>(
        known->means, cv::flann::KDTreeIndexParams(impl_->config.flann_trees));
  impl_->objects.push_back(std::move(known));
  return static_cast<int>(impl_->objects.size()) - 1;
}

size_t Recognizer::objectCount() const { return impl_->objects.size(); }
const std::string& Recognizer::objectName(int object) const {
  return impl_->objects.at(object)->name;
}
const RecognitionTimes& Recognizer::lastTimes() const { return impl_->times; }
const Camera& Recognizer::camera() const { return impl_->camera; }

ImageFeatures Recognizer::detect(const cv::Mat& frame) const {
  if (frame.empty()) throw Error("recognize: empty frame");
  if (frame.cols != impl_->camera.width() || frame.rows != impl_->camera.height())
    throw Error("recognize: frame is " + std::to_string(frame.cols) + "x" +
                std::to_string(frame.rows) + " but the camera is " +
                std::to_string(impl_->camera.width()) + "x" +
                std::to_string(impl_->camera.height()));
  cv::Mat undistorted;
  impl_->undistorter.apply(frame, undistorted);
  ImageFeatures features = detectFeatures(undistorted, impl_->config.features);
  features.edges = edgeMap(undistorted);
  return features;
}

std::vector<Detection> Recognizer::recognize(const ImageFeatures& features, int object) {
  if (object < 0 || object >= static_cast<int>(impl_->objects.size()))
    throw Error("recognize: no object " + std::to_string(object));
  return impl_->recognizeObject(features, object);
}

std::vector<Detection> Recognizer::recognize(const cv::Mat& frame,
                                             const std::vector<int>& objects) {
  auto t0 = Clock::now();
  const ImageFeatures features = detect(frame);
  impl_->times.features_ms = msSince(t0);
  impl_->times.object_ms.assign(impl_->objects.size(), 0.0);
  std::vector<int> ids = objects;
  if (ids.empty())
    for (size_t i = 0; i < impl_->objects.size(); ++i) ids.push_back(static_cast<int>(i));
  std::vector<Detection> out;
  for (int id : ids) {
    t0 = Clock::now();
    const auto found = recognize(features, id);
    impl_->times.object_ms[id] = msSince(t0);
    out.insert(out.end(), found.begin(), found.end());
  }
  return impl_->dropOverlapping(std::move(out));
}

}  // namespace blort
