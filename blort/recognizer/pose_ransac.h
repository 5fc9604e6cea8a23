#pragma once
// Pose from ambiguous 2D-3D matches (BLORT §V): RANSAC over P3P minimal samples with the paper's
// probabilistic termination, MSAC scoring, local optimisation and Levenberg-Marquardt refinement.
#include <Eigen/Core>
#include <random>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/se3.h"

namespace blort {

/// An image feature matched to a codebook entry, with the entry's 3D locations (object frame):
/// the correct one among them is unknown.
struct CandidateMatch {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  ///< undistorted image position (pixels)
  std::vector<Eigen::Vector3d> candidates;          ///< object-frame points (metres), >= 1
  int keypoint = -1;                                ///< caller's index of the image feature
};

/// A pose and, per match, the index of its inlying candidate (-1: outlier).
struct PoseHypothesis {
  Isometry3d camera_T_object = Isometry3d::Identity();
  int inliers = 0;
  double cost = 0;  ///< squared reprojection error truncated at inlier_px^2, summed (pixels^2)
  std::vector<int> chosen;
};

/// Parameters of the pose RANSAC.
struct PoseRansacConfig {
  double inlier_px = 4.0;     ///< reprojection error bound of an inlier (pixels)
  double eta0 = 0.01;         ///< accepted probability of missing the best pose (termination)
  int max_iterations = 2000;  ///< iteration cap (cost bound when nothing is there)
  /// Draw a match with probability proportional to 1 / (its candidates), instead of uniformly.
  /// A draw yields a correct (match, candidate) pair with probability P(inlier) / candidates,
  /// so matches to entries seen at one place are worth more; for an inlier share independent
  /// of the candidate count this never lowers the all-inlier rate (Cauchy-Schwarz). The
  /// termination rule uses the same draw distribution, so it stays exact.
  bool guided_sampling = true;
  /// Every other sample takes its second and third match within this image distance of the
  /// first (pixels; 0: never). An object is compact in the image and clutter spread out, so
  /// near a correct match inliers are denser (NAPSAC). The termination rule counts only the
  /// global draws, so it stays conservative.
  double local_sampling_px = 0;
  /// Local optimisation (LO-RANSAC): each new best hypothesis is refined on its inliers before
  /// it is kept, so the termination rule sees the refined (larger) inlier share.
  bool local_optimization = true;
  int keep = 4;           ///< distinct hypotheses returned (rotations more than 2 deg apart)
  void validate() const;  ///< throws blort::Error naming the bad field
};

/// Estimates camera_T_object from CandidateMatches of one camera (pinhole, undistorted).
class PoseRansac {
 public:
  PoseRansac(const Camera& camera, const PoseRansacConfig& config);

  /// MSAC score: each match costs its smallest squared reprojection error over its candidates,
  /// truncated at inlier_px^2; matches under the bound are inliers (closest candidate chosen).
  /// Unlike an inlier count, the truncated cost prefers the exact pose over a nearly-as-
  /// consistent one, e.g. the mirrored tilt of a single planar face.
  PoseHypothesis score(const std::vector<CandidateMatch>& matches,
                       const Isometry3d& camera_T_object) const;
  /// The best `keep` distinct hypotheses, cheapest first (empty with fewer than 4 matches);
  /// `iterations` receives the number of samples drawn.
  std::vector<PoseHypothesis> run(const std::vector<CandidateMatch>& matches, std::mt19937& rng,
                                  int& iterations) const;
  /// Levenberg-Marquardt on the inliers, re-scored, up to three rounds (matches that become
  /// consistent at the better pose join); returns h unchanged when nothing improves.
  PoseHypothesis refine(const std::vector<CandidateMatch>& matches, PoseHypothesis h) const;
  /// Levenberg-Marquardt on the matches within bound_px of h's pose only (their closest
  /// candidates), re-scored at inlier_px: matches that are inliers by a wrong candidate or a
  /// wrong match a few pixels off pull a pose fitted at inlier_px; h unchanged with fewer than 6.
  PoseHypothesis polish(const std::vector<CandidateMatch>& matches, const PoseHypothesis& h,
                        double bound_px) const;
  /// The poses of the inlier set as a plane (IPPE's two solutions) when the inliers are
  /// coplanar, else none: a single box face has a mirrored-tilt twin nearly as consistent.
  std::vector<Isometry3d> planarAlternatives(const std::vector<CandidateMatch>& matches,
                                             const PoseHypothesis& h) const;
  /// Probability that one (match, candidate) draw of the sampler is a correct pair under h.
  double drawInlierProbability(const std::vector<CandidateMatch>& matches,
                               const PoseHypothesis& h) const;

 private:
  std::vector<double> drawWeights(const std::vector<CandidateMatch>& matches) const;
  std::vector<std::vector<int>> neighbourhoods(const std::vector<CandidateMatch>& matches) const;
  void keepDistinct(std::vector<PoseHypothesis>& list, PoseHypothesis h) const;

  Camera camera_;
  PoseRansacConfig config_;
};

}  // namespace blort
