#include "blort/recognizer/recognizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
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

/// Outline support (share of the outline on same-orientation edges) by which one tied pose must
/// beat another to be preferred: printed texture lies on the edge map too, so supports within
/// a few percent say nothing.
constexpr double kSupportMargin = 0.15;

/// RootSIFT of unit-L2 SIFT rows (RecognizerConfig::root_sift); the result is unit-L2 again.
cv::Mat rootSift(const cv::Mat& descriptors) {
  cv::Mat out(descriptors.size(), CV_32F);
  for (int r = 0; r < descriptors.rows; ++r) {
    const float* in = descriptors.ptr<float>(r);
    float* o = out.ptr<float>(r);
    double l1 = 0;
    for (int c = 0; c < descriptors.cols; ++c) l1 += std::abs(in[c]);
    const double scale = l1 > 0 ? 1.0 / l1 : 0.0;
    for (int c = 0; c < descriptors.cols; ++c)
      o[c] = static_cast<float>(std::sqrt(std::abs(in[c]) * scale));
  }
  return out;
}

}  // namespace

void RecognizerConfig::validate() const {
  // The checks name each field by its YAML key; the prefix says which file kind it belongs to.
  const auto check_ranges = [this] {
    features.validate();
    if (matcher != "flann" && matcher != "brute")
      throw Error("matcher must be 'flann' or 'brute', not '" + matcher + "'");
    if (!(ratio > 0 && ratio <= 1)) throw Error("ratio must be in (0, 1]");
    if (flann_trees < 1 || flann_checks < 1)
      throw Error("flann_trees and flann_checks must be >= 1");
    if (max_candidates < 1) throw Error("max_candidates must be >= 1");
    ransac.validate();
    if (!(polish_px >= 0)) throw Error("polish_px must be >= 0");
    if (!(rematch_ratio >= 0 && rematch_ratio <= 1)) throw Error("rematch_ratio must be in [0, 1]");
    if (min_inliers < 4) throw Error("min_inliers must be >= 4");
    if (!(min_confidence >= 0 && min_confidence <= 1))
      throw Error("min_confidence must be in [0, 1]");
    outline.validate();
    if (!(outline_min_gain >= 0 && outline_min_gain <= 1))
      throw Error("outline_min_gain must be in [0, 1]");
    if (max_instances < 1) throw Error("max_instances must be >= 1");
    if (!(max_overlap >= 0 && max_overlap <= 1)) throw Error("max_overlap must be in [0, 1]");
  };
  try {
    check_ranges();
  } catch (const Error& e) {
    throw Error(std::string("invalid recognizer config: ") + e.what());
  }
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
  PoseRansac ransac;

  Impl(const Camera& cam, const RecognizerConfig& cfg)
      : camera(cam), config(cfg), undistorter(cam), rng(cfg.seed), ransac(cam, config.ransac) {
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

  /// The descriptors matched against the codebooks: the image's, as RootSIFT when configured.
  cv::Mat queryDescriptors(const ImageFeatures& features) const {
    return config.root_sift ? rootSift(features.descriptors) : features.descriptors;
  }

  /// The nearest codebook entries of every image feature, nearest first: 2, or 6 when the ratio
  /// is taken to another surface point. Searched once per object and frame; each instance's
  /// ratio test then only skips the features already used.
  struct Neighbours {
    cv::Mat indices;  // CV_32S, one row per feature (-1: none)
    cv::Mat dists;    // CV_32F, squared distances
    int count = 0;
  };
  Neighbours nearestEntries(const cv::Mat& query, const KnownObject& object) const {
    Neighbours n;
    if (query.rows == 0 || object.means.rows < 2) return n;
    n.count = config.ratio_to_other_point ? std::min(6, object.means.rows) : 2;
    if (config.matcher == "flann") {
      object.index->knnSearch(query, n.indices, n.dists, n.count,
                              cv::flann::SearchParams(config.flann_checks));
      return n;
    }
    std::vector<std::vector<cv::DMatch>> knn;
    cv::BFMatcher(cv::NORM_L2).knnMatch(query, object.means, knn, n.count);
    n.indices.create(static_cast<int>(knn.size()), n.count, CV_32S);
    n.dists.create(static_cast<int>(knn.size()), n.count, CV_32F);
    for (size_t i = 0; i < knn.size(); ++i)
      for (int k = 0; k < n.count; ++k) {
        n.indices.at<int>(static_cast<int>(i), k) = knn[i][k].trainIdx;
        n.dists.at<float>(static_cast<int>(i), k) = knn[i][k].distance * knn[i][k].distance;
      }
    return n;
  }

  /// Ratio-test matches among the available features (the second neighbour as set by
  /// RecognizerConfig::ratio_to_other_point), each with its entry's 3D candidates.
  std::vector<CandidateMatch> ratioMatches(const ImageFeatures& features, const KnownObject& object,
                                           const Neighbours& n,
                                           const std::vector<bool>& available) const {
    std::vector<CandidateMatch> out;
    const float ratio2 = static_cast<float>(config.ratio * config.ratio);
    for (int i = 0; i < n.indices.rows; ++i) {
      if (!available[i]) continue;
      const int best = n.indices.at<int>(i, 0);
      if (best < 0) continue;
      int second = 1;
      while (config.ratio_to_other_point && second + 1 < n.count &&
             n.indices.at<int>(i, second) >= 0 &&
             sharePoint(object.locations[best], object.locations[n.indices.at<int>(i, second)]))
        ++second;
      if (!(n.dists.at<float>(i, 0) < ratio2 * n.dists.at<float>(i, second))) continue;
      CandidateMatch m;
      m.keypoint = i;
      m.pixel = Eigen::Vector2d(features.keypoints[i].pt.x, features.keypoints[i].pt.y);
      const auto& locs = object.locations[best];
      m.candidates.assign(locs.begin(),
                          locs.begin() + std::min<size_t>(locs.size(), config.max_candidates));
      out.push_back(std::move(m));
    }
    return out;
  }

  /// RecognizerConfig::rematch_ratio: every available feature with the locations of all its
  /// nearest entries within 1 / rematch_ratio of the nearest distance (no ratio test).
  std::vector<CandidateMatch> rematches(const ImageFeatures& features, const KnownObject& object,
                                        const Neighbours& n,
                                        const std::vector<bool>& available) const {
    std::vector<CandidateMatch> out;
    const float bound = static_cast<float>(1.0 / (config.rematch_ratio * config.rematch_ratio));
    const size_t cap = static_cast<size_t>(2 * config.max_candidates);
    for (int i = 0; i < n.indices.rows; ++i) {
      if (!available[i] || n.indices.at<int>(i, 0) < 0) continue;
      CandidateMatch m;
      m.keypoint = i;
      m.pixel = Eigen::Vector2d(features.keypoints[i].pt.x, features.keypoints[i].pt.y);
      const float nearest = n.dists.at<float>(i, 0);
      for (int k = 0; k < n.count && m.candidates.size() < cap; ++k) {
        const int entry = n.indices.at<int>(i, k);
        if (entry < 0 || n.dists.at<float>(i, k) > bound * nearest) break;
        for (const Eigen::Vector3d& p : object.locations[entry])
          if (m.candidates.size() < cap) m.candidates.push_back(p);
      }
      out.push_back(std::move(m));
    }
    return out;
  }

  /// Share of the pose's projected outline (silhouette boundary pixels) that lies on an image
  /// edge of about the same orientation (the outline normal's edgeMap() bin or a neighbouring
  /// one, i.e. within ~34 deg): a wrong pose that explains the same features draws its outline
  /// across the object's print or the background, whose edges mostly run other ways.
  double outlineSupport(const KnownObject& object, const Isometry3d& camera_T_object,
                        const cv::Mat& edges) const {
    return outlineSupport(projectSilhouette(object.mesh, camera, camera_T_object), edges);
  }
  /// The same for an already projected silhouette (CV_8U mask, camera size).
  static double outlineSupport(const cv::Mat& silhouette, const cv::Mat& edges) {
    cv::Mat inner, outline, soft, gx, gy;
    cv::erode(silhouette, inner, cv::Mat());
    cv::subtract(silhouette, inner, outline);
    // Normals from the smoothed mask: a raw 3x3 Sobel of a staircase quantises them to 45 deg.
    cv::GaussianBlur(silhouette, soft, cv::Size(7, 7), 1.5);
    cv::Sobel(soft, gx, CV_32F, 1, 0, 3);
    cv::Sobel(soft, gy, CV_32F, 0, 1, 3);
    int total = 0, supported = 0;
    for (int y = 0; y < outline.rows; ++y) {
      const uchar* o = outline.ptr<uchar>(y);
      const uchar* e = edges.ptr<uchar>(y);
      for (int x = 0; x < outline.cols; ++x) {
        if (!o[x]) continue;
        ++total;
        const int b = orientationBin(gx.at<float>(y, x), gy.at<float>(y, x));
        const int n = kEdgeOrientationBins;
        const int near = (1 << b) | (1 << ((b + 1) % n)) | (1 << ((b + n - 1) % n));
        supported += (e[x] & near) != 0;
      }
    }
    return total > 0 ? static_cast<double>(supported) / total : 0.0;
  }

  /// Whether edges is an edge map of this camera's images (ImageFeatures::edges is optional).
  bool hasEdgeMap(const cv::Mat& edges) const {
    return !edges.empty() && edges.size() == cv::Size(camera.width(), camera.height());
  }

  /// The cheapest refined hypothesis, unless one costing at most kTieCost times as much has an
  /// outline clearly better supported by image edges (by more than kSupportMargin). The planar
  /// twin of a single face (or a nearly planar inlier set seen from afar) reprojects its
  /// inliers as well as the true pose, so the reprojection cost alone decides such ties by
  /// noise (observed: 1552 vs 1558 px^2 for poses 30 deg apart, outline support 0.58 vs 0.91).
  /// The margin is there because printed texture also lies on the edge map: supports within a
  /// few percent say nothing. `ties` receives the other distinct tied hypotheses' poses.
  PoseHypothesis chooseAmongTies(std::vector<PoseHypothesis> refined, const KnownObject& object,
                                 const cv::Mat& edges, std::vector<Isometry3d>& ties) const {
    constexpr double kTieCost = 1.15;
    std::sort(refined.begin(), refined.end(),
              [](const PoseHypothesis& a, const PoseHypothesis& b) { return a.cost < b.cost; });
    const bool with_edges = hasEdgeMap(edges);
    std::vector<size_t> tied{0};
    size_t best = 0;
    double best_support =
        with_edges ? outlineSupport(object, refined.front().camera_T_object, edges) : 0.0;
    for (size_t i = 1; i < refined.size(); ++i) {
      if (refined[i].cost > kTieCost * refined.front().cost) break;
      bool duplicate = false;
      for (size_t j : tied)
        duplicate = duplicate || samePose(refined[i].camera_T_object, refined[j].camera_T_object,
                                          M_PI / 180, 1e-3);
      if (duplicate) continue;
      tied.push_back(i);
      if (!with_edges) continue;
      const double support = outlineSupport(object, refined[i].camera_T_object, edges);
      if (support > best_support + kSupportMargin) {
        best_support = support;
        best = i;
      }
    }
    ties.clear();
    for (size_t i : tied)
      if (i != best) ties.push_back(refined[i].camera_T_object);
    return std::move(refined[best]);
  }

  /// Poses within rotation_rad and translation_m of each other.
  static bool samePose(const Isometry3d& a, const Isometry3d& b, double rotation_rad,
                       double translation_m) {
    return rotationDistance(a, b) < rotation_rad &&
           (a.translation() - b.translation()).norm() < translation_m;
  }

  /// Two rounds of PoseRansac::polish at config.polish_px; a round that would leave fewer than
  /// min_inliers inliers is not taken (polishing must not lose a detection).
  PoseHypothesis polish(const std::vector<CandidateMatch>& matches, PoseHypothesis h) const {
    if (config.polish_px <= 0) return h;
    for (int round = 0; round < 2; ++round) {
      PoseHypothesis polished = ransac.polish(matches, h, config.polish_px);
      if (polished.inliers < config.min_inliers) break;
      h = std::move(polished);
    }
    return h;
  }

  /// RecognizerConfig::outline_alignment: h's pose with its contour pulled onto the image's
  /// edgels, its inliers among `matches` (at inlier_px) held in place; h itself when the
  /// aligned pose keeps fewer than min_inliers of them.
  PoseHypothesis alignOutline(const KnownObject& object, const ImageFeatures& features,
                              const std::vector<CandidateMatch>& matches, PoseHypothesis h) const {
    if (!config.outline_alignment || !hasEdgeMap(features.edgels)) return h;
    const PoseHypothesis scored = ransac.score(matches, h.camera_T_object);
    std::vector<AnchorPoint> anchors;
    for (size_t i = 0; i < matches.size(); ++i)
      if (scored.chosen[i] >= 0)
        anchors.push_back({matches[i].pixel, matches[i].candidates[scored.chosen[i]]});
    const OutlineAligner aligner(camera, object.mesh, config.outline);
    PoseHypothesis aligned = ransac.score(
        matches, aligner.align(features.edgels, h.camera_T_object, anchors).camera_T_object);
    if (aligned.inliers < config.min_inliers) return h;
    // Only a clearly better supported outline replaces the keypoints' pose: where the outline
    // already fits, the alignment only trades keypoint noise for edgel noise.
    const double before = outlineSupport(object, h.camera_T_object, features.edges);
    const double after = outlineSupport(object, aligned.camera_T_object, features.edges);
    return after >= before + config.outline_min_gain ? aligned : h;
  }

  /// h, or a tied hypothesis that, polished and aligned as h was, has an outline clearly better
  /// supported (by kSupportMargin, as in chooseAmongTies). Before alignment a tilt error hides in
  /// the keypoint noise of both; after it, the true one's outline lies on the image's edges
  /// (Table I, dim light: the two remaining poses 13-19 deg off each had the truth as a tie).
  PoseHypothesis bestAlignedTie(const KnownObject& object, const ImageFeatures& features,
                                const std::vector<CandidateMatch>& matches,
                                const std::vector<Isometry3d>& ties, PoseHypothesis h) const {
    if (!config.outline_alignment || ties.empty() || !hasEdgeMap(features.edges)) return h;
    double best_support = outlineSupport(object, h.camera_T_object, features.edges);
    for (const Isometry3d& tie : ties) {
      if (samePose(tie, h.camera_T_object, 2 * M_PI / 180, 0.01)) continue;
      PoseHypothesis t = polish(matches, ransac.score(matches, tie));
      if (t.inliers < config.min_inliers) continue;
      t = alignOutline(object, features, matches, std::move(t));
      const double support = outlineSupport(object, t.camera_T_object, features.edges);
      if (support > best_support + kSupportMargin) {
        best_support = support;
        h = std::move(t);
      }
    }
    return h;
  }

  /// A detection with its projected silhouette (CV_8U mask, camera size).
  struct Found {
    Detection detection;
    cv::Mat silhouette;
  };

  /// Keeps, among detections of different objects whose silhouettes overlap by more than
  /// config.max_overlap of the smaller one, the one with more inliers; order is preserved.
  std::vector<Detection> dropOverlapping(std::vector<Found> found) const {
    std::vector<Detection> detections;
    for (Found& f : found) detections.push_back(std::move(f.detection));
    if (config.max_overlap >= 1 || detections.size() < 2) return detections;
    std::vector<double> areas;
    for (const Found& f : found) areas.push_back(cv::countNonZero(f.silhouette));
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
        cv::bitwise_and(found[weak].silhouette, found[strong].silhouette, common);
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

  /// Instances of one object among the features (query: queryDescriptors(features)).
  std::vector<Found> recognizeObject(const ImageFeatures& features, const cv::Mat& query, int id) {
    const KnownObject& object = *objects.at(id);
    std::vector<Found> out;
    std::vector<bool> available(features.size(), true);
    const Neighbours neighbours = nearestEntries(query, object);
    for (int instance = 0; instance < config.max_instances; ++instance) {
      const std::vector<CandidateMatch> matches =
          ratioMatches(features, object, neighbours, available);
      int iterations = 0;
      const std::vector<PoseHypothesis> hypotheses = ransac.run(matches, rng, iterations);
      if (hypotheses.empty() || hypotheses.front().inliers < config.min_inliers) break;
      // Refine the best few distinct hypotheses and the planar twin of each; keep the cheapest,
      // or among near-ties the one whose outline the image's edges support best.
      std::vector<PoseHypothesis> refined;
      for (const PoseHypothesis& start : hypotheses) {
        std::vector<PoseHypothesis> starts{start};
        for (const Isometry3d& alt : ransac.planarAlternatives(matches, start))
          if (alt.matrix().allFinite() && alt.translation().z() > 0)
            starts.push_back(ransac.score(matches, orthonormalized(alt)));
        for (PoseHypothesis& s : starts)
          if (s.inliers >= 4) refined.push_back(ransac.refine(matches, std::move(s)));
      }
      if (refined.empty()) break;
      // Pose-guided re-matching (rematch_ratio): each hypothesis is refined on the re-matches,
      // then compared on the ratio-test matches as without it; the detection counts the
      // re-matches.
      const std::vector<CandidateMatch> rematched =
          config.rematch_ratio > 0 ? rematches(features, object, neighbours, available)
                                   : std::vector<CandidateMatch>{};
      const std::vector<CandidateMatch>& fit = config.rematch_ratio > 0 ? rematched : matches;
      if (config.rematch_ratio > 0)
        for (PoseHypothesis& r : refined)
          r = ransac.score(
              matches, ransac.refine(fit, ransac.score(fit, r.camera_T_object)).camera_T_object);
      std::vector<Isometry3d> ties;
      PoseHypothesis h = chooseAmongTies(std::move(refined), object, features.edges, ties);
      // The polish fits on the ratio-test matches only: among the re-matches, chance inliers
      // within polish_px are dense enough on a small object to pull its depth (Table I at 1 m).
      h = polish(matches, std::move(h));
      h = alignOutline(object, features, matches, std::move(h));
      h = bestAlignedTie(object, features, matches, ties, std::move(h));
      if (config.rematch_ratio > 0) h = ransac.score(fit, h.camera_T_object);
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
      if (hasEdgeMap(features.edges))
        d.outline_support = outlineSupport(silhouette, features.edges);
      // Alternatives: the ties that stay distinct from the polished pose (2 deg or 1 cm).
      for (const Isometry3d& t : ties)
        if (d.alternatives.size() < 3 && !samePose(t, h.camera_T_object, 2 * M_PI / 180, 0.01))
          d.alternatives.push_back(t);
      for (size_t k = 0; k < features.size(); ++k) {
        const cv::Point p(cvRound(features.keypoints[k].pt.x), cvRound(features.keypoints[k].pt.y));
        if (p.inside(cv::Rect(0, 0, silhouette.cols, silhouette.rows)) && silhouette.at<uchar>(p)) {
          ++d.detected;
          available[k] = false;  // a further instance must be elsewhere in the image
        }
      }
      for (size_t i = 0; i < fit.size(); ++i)
        if (h.chosen[i] >= 0) available[fit[i].keypoint] = false;
      d.confidence =
          d.detected > 0 ? std::min(1.0, static_cast<double>(d.inliers) / d.detected) : 0.0;
      if (d.confidence < config.min_confidence) break;
      out.push_back({d, silhouette});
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
  known->means =
      impl_->config.root_sift ? rootSift(object.codebook.means()) : object.codebook.means().clone();
  if (known->means.rows < 2)
    throw Error("object '" + object.name + "': codebook has fewer than 2 entries");
  for (size_t e = 0; e < object.codebook.entryCount(); ++e) {
    std::vector<Eigen::Vector3d> locs;
    for (const auto& p : object.codebook.locations(e)) locs.push_back(p.cast<double>());
    known->locations.push_back(std::move(locs));
  }
  if (impl_->config.matcher == "flann") {
    // cv::flann draws its kd-tree splits from this thread's cv::theRNG(): seeded for the
    // build (and restored after), the index and so every recognition result no longer depend
    // on what the process ran before.
    const cv::RNG callers = cv::theRNG();
    cv::theRNG() = cv::RNG(impl_->config.seed + impl_->objects.size());
    known->index = std::make_unique<cv::flann::Index>(
        known->means, cv::flann::KDTreeIndexParams(impl_->config.flann_trees));
    cv::theRNG() = callers;
  }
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
  features.edgels = orientedEdgels(undistorted);
  features.edges = spreadEdgels(features.edgels);
  return features;
}

std::vector<Detection> Recognizer::recognize(const ImageFeatures& features, int object) {
  if (object < 0 || object >= static_cast<int>(impl_->objects.size()))
    throw Error("recognize: no object " + std::to_string(object));
  std::vector<Detection> out;
  for (Impl::Found& f : impl_->recognizeObject(features, impl_->queryDescriptors(features), object))
    out.push_back(std::move(f.detection));
  return out;
}

std::vector<Detection> Recognizer::recognize(const cv::Mat& frame,
                                             const std::vector<int>& objects) {
  auto t0 = Clock::now();
  const ImageFeatures features = detect(frame);
  const cv::Mat query = impl_->queryDescriptors(features);
  impl_->times.features_ms = msSince(t0);
  impl_->times.object_ms.assign(impl_->objects.size(), 0.0);
  std::vector<int> ids = objects;
  if (ids.empty())
    for (size_t i = 0; i < impl_->objects.size(); ++i) ids.push_back(static_cast<int>(i));
  std::vector<Impl::Found> found;
  for (int id : ids) {
    if (id < 0 || id >= static_cast<int>(impl_->objects.size()))
      throw Error("recognize: no object " + std::to_string(id));
    t0 = Clock::now();
    for (Impl::Found& f : impl_->recognizeObject(features, query, id))
      found.push_back(std::move(f));
    impl_->times.object_ms[id] = msSince(t0);
  }
  return impl_->dropOverlapping(std::move(found));
}

}  // namespace blort
