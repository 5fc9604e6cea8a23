// Pose RANSAC on synthetic ambiguous 2D-3D matches: it finds the pose among outliers and
// multi-candidate matches, guided sampling needs fewer samples, the termination rule adapts.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "blort/core/error.h"
#include "blort/recognizer/pose_ransac.h"
#include "support/test_util.h"

namespace blort {
namespace {

constexpr double kDeg = M_PI / 180;

Isometry3d truePose() {
  return makeTransformThetaU(Eigen::Vector3d(0.03, -0.02, 0.5), Eigen::Vector3d(0.4, -0.6, 0.3));
}

/// A random point on the surface of a 10 x 8 x 6 cm box centred at the origin (object frame).
Eigen::Vector3d boxPoint(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Vector3d half(0.05, 0.04, 0.03);
  Eigen::Vector3d p(u(rng) * half.x(), u(rng) * half.y(), u(rng) * half.z());
  const int axis = std::uniform_int_distribution<int>(0, 2)(rng);
  p(axis) = (u(rng) < 0 ? -1 : 1) * half(axis);
  return p;
}

/// Matches as SIFT against a codebook gives them: `inliers` correct ones (0.5 px noise), the
/// rest with random pixels; every match has 1..max_candidates 3D candidates, the correct one (for
/// inliers) at a random position among them.
std::vector<CandidateMatch> makeMatches(int inliers, int outliers, int max_candidates,
                                        unsigned seed) {
  std::mt19937 rng(seed);
  const Camera camera = test::vgaCamera();
  const Isometry3d camera_T_object = truePose();
  std::normal_distribution<double> noise(0, 0.5);
  std::uniform_int_distribution<int> count(1, max_candidates);
  std::uniform_real_distribution<double> px(0, 640), py(0, 480);
  std::vector<CandidateMatch> matches;
  for (int i = 0; i < inliers + outliers; ++i) {
    CandidateMatch m;
    m.keypoint = i;
    const int n = count(rng);
    for (int c = 0; c < n; ++c) m.candidates.push_back(boxPoint(rng));
    if (i < inliers) {
      const Eigen::Vector3d X = boxPoint(rng);
      m.candidates[std::uniform_int_distribution<int>(0, n - 1)(rng)] = X;
      m.pixel = camera.project(camera_T_object * X) + Eigen::Vector2d(noise(rng), noise(rng));
    } else {
      m.pixel = Eigen::Vector2d(px(rng), py(rng));
    }
    matches.push_back(std::move(m));
  }
  std::shuffle(matches.begin(), matches.end(), rng);
  return matches;
}

/// RANSAC with its own random stream seeded by `seed`; `iterations` gets the samples drawn.
std::vector<PoseHypothesis> runRansac(const PoseRansac& ransac,
                                      const std::vector<CandidateMatch>& matches, unsigned seed,
                                      int& iterations) {
  std::mt19937 rng(seed);
  return ransac.run(matches, rng, iterations);
}

}  // namespace

TEST(PoseRansac, FindsThePoseAmongOutliersAndAmbiguousMatches) {
  const Camera camera = test::vgaCamera();
  for (unsigned seed = 1; seed <= 5; ++seed) {
    // 25% of the matches are inliers, and they carry up to 4 candidates each like the rest.
    const std::vector<CandidateMatch> matches = makeMatches(40, 120, 4, seed);
    PoseRansacConfig config;
    config.max_iterations = 20000;
    const PoseRansac ransac(camera, config);
    int iterations = 0;
    const std::vector<PoseHypothesis> found = runRansac(ransac, matches, seed, iterations);
    ASSERT_FALSE(found.empty()) << seed;
    const PoseHypothesis best = ransac.refine(matches, found.front());
    EXPECT_LT((best.camera_T_object.translation() - truePose().translation()).norm(), 0.002)
        << seed;
    EXPECT_LT(rotationDistance(best.camera_T_object, truePose()) / kDeg, 0.5) << seed;
    EXPECT_GE(best.inliers, 38) << seed;  // random outliers can hit by chance, inliers all join
    EXPECT_LT(iterations, config.max_iterations) << seed;  // ended by the termination rule
  }
}

TEST(PoseRansac, GuidedSamplingNeedsFewerSamples) {
  // Inliers with 1..6 candidates among outliers with 1..6: the exact draw-inlier probability of
  // the guided sampler is higher, so fewer iterations reach the same confidence.
  const Camera camera = test::vgaCamera();
  long uniform_iterations = 0, guided_iterations = 0;
  int uniform_found = 0, guided_found = 0;
  for (unsigned seed = 1; seed <= 12; ++seed) {
    const std::vector<CandidateMatch> matches = makeMatches(30, 90, 6, 100 + seed);
    for (bool guided : {false, true}) {
      PoseRansacConfig config;
      config.guided_sampling = guided;
      config.local_optimization = false;  // compare the samplers alone
      config.max_iterations = 50000;
      const PoseRansac ransac(camera, config);
      int iterations = 0;
      const std::vector<PoseHypothesis> found = runRansac(ransac, matches, seed, iterations);
      // Judged after refinement: an unrefined pose from 3 noisy points can be a degree or two off.
      const bool right =
          !found.empty() && rotationDistance(ransac.refine(matches, found.front()).camera_T_object,
                                             truePose()) < kDeg;
      (guided ? guided_iterations : uniform_iterations) += iterations;
      (guided ? guided_found : uniform_found) += right;
    }
  }
  std::printf("iterations over 12 problems: uniform %ld, guided %ld (right %d / %d)\n",
              uniform_iterations, guided_iterations, uniform_found, guided_found);
  EXPECT_GE(guided_found, uniform_found - 1);
  EXPECT_GE(guided_found, 11);
  EXPECT_LT(guided_iterations, 0.8 * uniform_iterations);
}

TEST(PoseRansac, LocalOptimisationEndsSooner) {
  // LO refines each new best hypothesis: its inlier share, and so the termination estimate, is
  // that of the refined pose, and RANSAC stops earlier.
  const Camera camera = test::vgaCamera();
  long plain = 0, optimised = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const std::vector<CandidateMatch> matches = makeMatches(40, 80, 3, 200 + seed);
    for (bool lo : {false, true}) {
      PoseRansacConfig config;
      config.local_optimization = lo;
      config.inlier_px = 2.0;  // tight: unrefined 3-point poses miss some true inliers
      const PoseRansac ransac(camera, config);
      int iterations = 0;
      const std::vector<PoseHypothesis> found = runRansac(ransac, matches, seed, iterations);
      ASSERT_FALSE(found.empty());
      EXPECT_LT(rotationDistance(found.front().camera_T_object, truePose()) / kDeg, 2.0);
      (lo ? optimised : plain) += iterations;
    }
  }
  std::printf("iterations over 10 problems: plain %ld, with local optimisation %ld\n", plain,
              optimised);
  EXPECT_LT(optimised, plain);
}

TEST(PoseRansac, PolishingOnCloseMatchesRemovesTheBiasOfNearInliers) {
  // 40 correct matches (0.3 px noise) and 20 that land 3 px to the right of their point (wrong
  // candidates or neighbouring features): all are inliers at 4 px and pull the refined pose
  // sideways; polishing on the matches within 1.5 px of it fits the correct ones only.
  const Camera camera = test::vgaCamera();
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, 0.3);
  std::vector<CandidateMatch> matches;
  for (int i = 0; i < 60; ++i) {
    CandidateMatch m;
    m.candidates.push_back(boxPoint(rng));
    m.pixel = camera.project(truePose() * m.candidates[0]) +
              Eigen::Vector2d(noise(rng) + (i >= 40 ? 3.0 : 0.0), noise(rng));
    matches.push_back(std::move(m));
  }
  const PoseRansac ransac(camera, PoseRansacConfig{});
  const PoseHypothesis refined = ransac.refine(matches, ransac.score(matches, truePose()));
  ASSERT_EQ(refined.inliers, 60);
  PoseHypothesis polished = refined;
  for (int round = 0; round < 2; ++round) polished = ransac.polish(matches, polished, 1.5);
  auto error = [](const PoseHypothesis& h) {
    return (h.camera_T_object.translation() - truePose().translation()).norm();
  };
  std::printf("translation error: refined at 4 px %.2f mm, polished at 1.5 px %.2f mm\n",
              error(refined) * 1e3, error(polished) * 1e3);
  EXPECT_LT(error(polished), 0.5 * error(refined));
  EXPECT_LT(error(polished), 0.001);
  EXPECT_EQ(polished.inliers, 60);  // re-scored at inlier_px: the pulled matches still count
  // Fewer than 6 matches within the bound: unchanged.
  const PoseHypothesis same = ransac.polish(matches, refined, 0.01);
  EXPECT_TRUE(same.camera_T_object.isApprox(refined.camera_T_object));
}

TEST(PoseRansac, TerminatesQuicklyOnCleanMatchesAndRejectsBadInput) {
  const Camera camera = test::vgaCamera();
  const std::vector<CandidateMatch> clean = makeMatches(60, 0, 1, 7);
  const PoseRansac ransac(camera, PoseRansacConfig{});
  std::mt19937 rng(3);
  int iterations = 0;
  EXPECT_FALSE(ransac.run(clean, rng, iterations).empty());
  EXPECT_LE(iterations, 5);  // w = 1: one all-inlier sample is enough
  EXPECT_TRUE(
      ransac.run(std::vector<CandidateMatch>(clean.begin(), clean.begin() + 3), rng, iterations)
          .empty());
  std::vector<CandidateMatch> broken = clean;
  broken[5].candidates.clear();
  EXPECT_THROW(ransac.run(broken, rng, iterations), Error);
  PoseRansacConfig bad;
  bad.eta0 = 1.5;
  EXPECT_THROW(PoseRansac(camera, bad), Error);
  bad = PoseRansacConfig{};
  bad.local_sampling_px = -1;
  EXPECT_THROW(PoseRansac(camera, bad), Error);
}

TEST(PoseRansac, LocalSamplingFindsACompactObjectAmongSpreadClutter) {
  // Inliers within a ~100 px blob, outliers all over the image: with local draws on every other
  // iteration the pose is still found, and the termination rule (global draws) still holds.
  const Camera camera = test::vgaCamera();
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const std::vector<CandidateMatch> matches = makeMatches(25, 150, 2, 300 + seed);
    PoseRansacConfig config;
    config.local_sampling_px = 120;
    config.max_iterations = 20000;
    const PoseRansac ransac(camera, config);
    int iterations = 0;
    const std::vector<PoseHypothesis> found = runRansac(ransac, matches, seed, iterations);
    ASSERT_FALSE(found.empty()) << seed;
    EXPECT_LT(rotationDistance(found.front().camera_T_object, truePose()) / kDeg, 2.0) << seed;
  }
}

}  // namespace blort
