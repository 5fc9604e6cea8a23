#include "blort/recognizer/pose_ransac.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <optional>

#include "blort/core/error.h"

namespace blort {
namespace {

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

/// The inliers' chosen 3D points and their pixels, as OpenCV wants them.
void inlierPairs(const std::vector<CandidateMatch>& matches, const PoseHypothesis& h,
                 std::vector<cv::Point3d>& object_points, std::vector<cv::Point2d>& image_points) {
  object_points.clear();
  image_points.clear();
  for (size_t i = 0; i < matches.size(); ++i) {
    if (h.chosen[i] < 0) continue;
    const Eigen::Vector3d& X = matches[i].candidates[h.chosen[i]];
    object_points.emplace_back(X.x(), X.y(), X.z());
    image_points.emplace_back(matches[i].pixel.x(), matches[i].pixel.y());
  }
}

/// Levenberg-Marquardt on the given pairs from camera_T_object; nothing when it diverges.
std::optional<Isometry3d> refineOnPairs(const std::vector<cv::Point3d>& object_points,
                                        const std::vector<cv::Point2d>& image_points,
                                        const cv::Mat& K, const Isometry3d& camera_T_object) {
  cv::Mat R, rvec, tvec;
  cv::eigen2cv(Eigen::Matrix3d(camera_T_object.linear()), R);
  cv::Rodrigues(R, rvec);
  cv::eigen2cv(Eigen::Vector3d(camera_T_object.translation()), tvec);
  cv::solvePnPRefineLM(object_points, image_points, K, cv::noArray(), rvec, tvec);
  const Isometry3d pose = toIsometry(rvec, tvec);
  if (!pose.matrix().allFinite()) return std::nullopt;
  return orthonormalized(pose);
}

/// Index drawn with probability proportional to the weights whose running sums are given.
int drawWeighted(const std::vector<double>& cumulative, std::mt19937& rng) {
  const double u = std::uniform_real_distribution<double>(0, cumulative.back())(rng);
  const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), u);
  return static_cast<int>(
      std::min<ptrdiff_t>(it - cumulative.begin(), static_cast<ptrdiff_t>(cumulative.size()) - 1));
}

/// One of `near` drawn by weight; -1 when it is empty.
int drawNear(const std::vector<int>& near, const std::vector<double>& weights, std::mt19937& rng) {
  if (near.empty()) return -1;
  double total = 0;
  for (int j : near) total += weights[j];
  double u = std::uniform_real_distribution<double>(0, total)(rng);
  for (int j : near)
    if ((u -= weights[j]) <= 0) return j;
  return near.back();
}

}  // namespace

void PoseRansacConfig::validate() const {
  if (!(inlier_px > 0)) throw Error("ransac_inlier_px must be > 0");
  if (!(eta0 > 0 && eta0 < 1)) throw Error("ransac_eta0 must be in (0, 1)");
  if (max_iterations < 1) throw Error("ransac_max_iterations must be >= 1");
  if (!(local_sampling_px >= 0)) throw Error("ransac_local_sampling_px must be >= 0");
  if (keep < 1) throw Error("ransac_keep must be >= 1");
}

PoseRansac::PoseRansac(const Camera& camera, const PoseRansacConfig& config)
    : camera_(camera), config_(config) {
  config_.validate();
}

PoseHypothesis PoseRansac::score(const std::vector<CandidateMatch>& matches,
                                 const Isometry3d& camera_T_object) const {
  PoseHypothesis h;
  h.camera_T_object = camera_T_object;
  h.chosen.assign(matches.size(), -1);
  const double bound2 = config_.inlier_px * config_.inlier_px;
  for (size_t i = 0; i < matches.size(); ++i) {
    double best = bound2;
    for (size_t c = 0; c < matches[i].candidates.size(); ++c) {
      const Eigen::Vector3d p = camera_T_object * matches[i].candidates[c];
      if (p.z() <= 0) continue;
      const double e2 = (camera_.project(p) - matches[i].pixel).squaredNorm();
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

std::vector<double> PoseRansac::drawWeights(const std::vector<CandidateMatch>& matches) const {
  std::vector<double> w(matches.size(), 1.0);
  if (config_.guided_sampling)
    for (size_t i = 0; i < matches.size(); ++i) w[i] = 1.0 / matches[i].candidates.size();
  return w;
}

double PoseRansac::drawInlierProbability(const std::vector<CandidateMatch>& matches,
                                         const PoseHypothesis& h) const {
  const std::vector<double> weights = drawWeights(matches);
  double p = 0, total = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    total += weights[i];
    if (h.chosen[i] >= 0) p += weights[i] / matches[i].candidates.size();
  }
  return total > 0 ? p / total : 0.0;
}

std::vector<std::vector<int>> PoseRansac::neighbourhoods(
    const std::vector<CandidateMatch>& matches) const {
  std::vector<std::vector<int>> near(matches.size());
  if (config_.local_sampling_px <= 0) return near;
  const double r2 = config_.local_sampling_px * config_.local_sampling_px;
  for (size_t i = 0; i < matches.size(); ++i)
    for (size_t j = i + 1; j < matches.size(); ++j)
      if ((matches[i].pixel - matches[j].pixel).squaredNorm() < r2) {
        near[i].push_back(static_cast<int>(j));
        near[j].push_back(static_cast<int>(i));
      }
  return near;
}

void PoseRansac::keepDistinct(std::vector<PoseHypothesis>& list, PoseHypothesis h) const {
  for (auto it = list.begin(); it != list.end(); ++it) {
    if (rotationDistance(it->camera_T_object, h.camera_T_object) > 2 * M_PI / 180) continue;
    if (it->cost <= h.cost) return;
    list.erase(it);
    break;
  }
  auto at = std::find_if(list.begin(), list.end(),
                         [&](const PoseHypothesis& o) { return o.cost > h.cost; });
  list.insert(at, std::move(h));
  if (list.size() > static_cast<size_t>(config_.keep)) list.pop_back();
}

std::vector<PoseHypothesis> PoseRansac::run(const std::vector<CandidateMatch>& matches,
                                            std::mt19937& rng, int& iterations) const {
  std::vector<PoseHypothesis> best;  // at most config_.keep, sorted by cost
  iterations = 0;
  if (matches.size() < 4) return best;
  for (const CandidateMatch& m : matches)
    if (m.candidates.empty()) throw Error("pose RANSAC: a match without 3D candidates");
  cv::Mat K;
  cv::eigen2cv(camera_.K(), K);
  const std::vector<double> weights = drawWeights(matches);
  std::vector<double> cumulative(weights.size());
  std::partial_sum(weights.begin(), weights.end(), cumulative.begin());
  const std::vector<std::vector<int>> near = neighbourhoods(matches);
  // BLORT §V: after each improvement, the iterations needed to draw one all-inlier sample with
  // probability 1 - eta0, N = log(eta0) / log(1 - w^3), from the best hypothesis' draw-inlier
  // probability w.
  double needed = config_.max_iterations;
  const double log_eta = std::log(config_.eta0);
  while (iterations < config_.max_iterations && iterations < needed) {
    ++iterations;
    const bool local = config_.local_sampling_px > 0 && iterations % 2 == 1;
    int idx[3];
    idx[0] = drawWeighted(cumulative, rng);
    idx[1] = local ? drawNear(near[idx[0]], weights, rng) : drawWeighted(cumulative, rng);
    idx[2] = local ? drawNear(near[idx[0]], weights, rng) : drawWeighted(cumulative, rng);
    if (idx[1] < 0 || idx[2] < 0) continue;
    if (idx[0] == idx[1] || idx[0] == idx[2] || idx[1] == idx[2]) continue;
    std::vector<cv::Point3f> object_points;
    std::vector<cv::Point2f> image_points;
    for (int k : idx) {
      const CandidateMatch& m = matches[k];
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
      PoseHypothesis h = score(matches, pose);
      if (h.inliers < 4 ||
          (best.size() == static_cast<size_t>(config_.keep) && h.cost >= best.back().cost))
        continue;
      const bool improved = best.empty() || h.cost < best.front().cost;
      if (improved && config_.local_optimization) h = refine(matches, std::move(h));
      keepDistinct(best, std::move(h));
      if (!improved) continue;
      const double w = drawInlierProbability(matches, best.front());
      const double miss = 1.0 - w * w * w;
      needed = miss <= 1e-12 ? 1 : (miss >= 1 ? config_.max_iterations : log_eta / std::log(miss));
    }
  }
  return best;
}

PoseHypothesis PoseRansac::refine(const std::vector<CandidateMatch>& matches,
                                  PoseHypothesis h) const {
  cv::Mat K;
  cv::eigen2cv(camera_.K(), K);
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  for (int round = 0; round < 3 && h.inliers >= 4; ++round) {
    inlierPairs(matches, h, object_points, image_points);
    const std::optional<Isometry3d> pose =
        refineOnPairs(object_points, image_points, K, h.camera_T_object);
    if (!pose) break;
    PoseHypothesis refined = score(matches, *pose);
    if (refined.cost >= h.cost) break;
    h = std::move(refined);
  }
  return h;
}

PoseHypothesis PoseRansac::polish(const std::vector<CandidateMatch>& matches,
                                  const PoseHypothesis& h, double bound_px) const {
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  const double bound2 = bound_px * bound_px;
  for (size_t i = 0; i < matches.size(); ++i) {
    if (h.chosen[i] < 0) continue;
    const Eigen::Vector3d& X = matches[i].candidates[h.chosen[i]];
    const Eigen::Vector3d p = h.camera_T_object * X;
    if (p.z() <= 0 || (camera_.project(p) - matches[i].pixel).squaredNorm() > bound2) continue;
    object_points.emplace_back(X.x(), X.y(), X.z());
    image_points.emplace_back(matches[i].pixel.x(), matches[i].pixel.y());
  }
  if (object_points.size() < 6) return h;
  cv::Mat K;
  cv::eigen2cv(camera_.K(), K);
  const std::optional<Isometry3d> pose =
      refineOnPairs(object_points, image_points, K, h.camera_T_object);
  return pose ? score(matches, *pose) : h;
}

std::vector<Isometry3d> PoseRansac::planarAlternatives(const std::vector<CandidateMatch>& matches,
                                                       const PoseHypothesis& h) const {
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  inlierPairs(matches, h, object_points, image_points);
  if (object_points.size() < 4) return {};
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : object_points) mean += Eigen::Vector3d(p.x, p.y, p.z);
  mean /= static_cast<double>(object_points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : object_points) {
    const Eigen::Vector3d d = Eigen::Vector3d(p.x, p.y, p.z) - mean;
    scatter += d * d.transpose();
  }
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues();
  if (ev(0) > 1e-6 * ev(2)) return {};  // not coplanar (thickness above 0.1% of the extent)
  cv::Mat K;
  cv::eigen2cv(camera_.K(), K);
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

}  // namespace blort
