// ParticleFilter on a synthetic likelihood: resampling, convergence, the wide re-search and the
// alignment hook, without any rendering; and the tracker configuration's range checks.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "blort/core/error.h"
#include "blort/core/se3.h"
#include "blort/tracker/particle_filter.h"
#include "support/test_util.h"

namespace blort {
namespace {

constexpr double kDeg = M_PI / 180.0;

Isometry3d poseAt(const Eigen::Vector3d& rotation, const Eigen::Vector3d& translation) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = so3Exp(rotation);
  T.translation() = translation;
  return T;
}

/// An edge score that peaks at `target`: m / n falls off with the rotation (scale 2 degrees) and
/// the translation (scale 1 cm) to it and is 0 beyond twice those, as an edge likelihood with
/// spread edges is flat beyond the spreading.
ParticleFilter::Evaluate peakedAt(const Isometry3d& target, double rotation_scale_deg = 2.0,
                                  int* evaluations = nullptr) {
  return [=](const std::vector<Isometry3d>& poses, std::vector<EdgeScore>& scores, double) {
    scores.resize(poses.size());
    for (size_t i = 0; i < poses.size(); ++i) {
      const double r = rotationDistance(poses[i], target) / (rotation_scale_deg * kDeg);
      const double t = (poses[i].translation() - target.translation()).norm() / 0.01;
      scores[i] = {static_cast<float>(100.0 * std::max(0.0, 1.0 - (r * r + t * t) / 4.0)), 100.0f};
    }
    if (evaluations) *evaluations += static_cast<int>(poses.size());
  };
}

ParticleFilterConfig smallFilter() {
  ParticleFilterConfig c;
  c.iterations = 3;
  c.particles = 100;
  return c;
}

TEST(SystematicResample, DrawsProportionallyToTheWeights) {
  const std::vector<int> picks = systematicResample({0.0, 3.0, 1.0}, 8, 0.5);
  ASSERT_EQ(picks.size(), 8u);
  EXPECT_EQ(std::count(picks.begin(), picks.end(), 0), 0);
  EXPECT_EQ(std::count(picks.begin(), picks.end(), 1), 6);
  EXPECT_EQ(std::count(picks.begin(), picks.end(), 2), 2);
}

TEST(ParticleFilter, ConvergesOntoANearbyPeak) {
  const Isometry3d start = poseAt({0.1, 0.2, 0.0}, {0.0, 0.0, 0.5});
  const Isometry3d target =
      poseAt(Eigen::Vector3d(0.1, 0.2, 0.0) + Eigen::Vector3d(1.5, -1.0, 0.5) * kDeg,
             {0.002, -0.001, 0.501});
  ParticleFilter filter(smallFilter(), Eigen::Vector3d::Zero(), 0.05, 7);
  filter.reset(start);
  FilterStep step{};
  for (int frame = 0; frame < 3; ++frame) step = filter.step(peakedAt(target));
  EXPECT_LT(rotationDistance(step.camera_T_object, target), 0.3 * kDeg);
  EXPECT_LT((step.camera_T_object.translation() - target.translation()).norm(), 0.0005);
  EXPECT_GT(step.mean_confidence, 0.9);
}

TEST(ParticleFilter, ResetToCandidatesSettlesOnTheOneTheLikelihoodPrefers) {
  // Two re-initialisation candidates 25 deg apart (a box face and its mirrored tilt): the
  // peak is at one of them, whichever comes first; from the other alone the filter stays put.
  const Isometry3d target = poseAt({0.3, -0.2, 0.1}, {0.01, 0.02, 0.5});
  const Isometry3d twin = poseAt({0.3 + 25 * kDeg, -0.2, 0.1}, {0.015, 0.01, 0.51});
  for (bool target_first : {true, false}) {
    ParticleFilter filter(smallFilter(), Eigen::Vector3d::Zero(), 0.05, 11);
    filter.reset(target_first ? std::vector<Isometry3d>{target, twin}
                              : std::vector<Isometry3d>{twin, target});
    const FilterStep step = filter.step(peakedAt(target));
    EXPECT_LT(rotationDistance(step.camera_T_object, target), 0.5 * kDeg) << target_first;
    EXPECT_LT((step.camera_T_object.translation() - target.translation()).norm(), 0.001);
  }
  ParticleFilter alone(smallFilter(), Eigen::Vector3d::Zero(), 0.05, 11);
  alone.reset(twin);
  EXPECT_GT(rotationDistance(alone.step(peakedAt(target)).camera_T_object, target), 10 * kDeg);
  EXPECT_THROW(alone.reset(std::vector<Isometry3d>{}), Error);
}

TEST(ParticleFilter, WideReSearchFindsAPeakBeyondTheNormalSpread) {
  // The peak is a 15 degree turn away and flat beyond 6 degrees from it: within one frame the
  // normal spread (2.5 degrees per axis, annealed) almost never lands on it (1 of 20 seeds),
  // the wide re-search (4x the sigmas, 3 more iterations) about every second time (9 of 20). A
  // real likelihood's coarse spreading gives it a wider slope than this flat-topped one.
  const Isometry3d start = poseAt({0.0, 0.3, 0.0}, {0.0, 0.0, 0.5});
  const Isometry3d target = poseAt({0.0, 0.3 + 15.0 * kDeg, 0.0}, {0.0, 0.0, 0.5});
  ParticleFilterConfig config = smallFilter();
  config.particles = 200;
  config.search_iterations = 3;
  int plain_found = 0, searched_found = 0, plain_evaluations = 0, searched_evaluations = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    for (double search_below : {0.0, 0.5}) {
      ParticleFilter filter(config, Eigen::Vector3d::Zero(), 0.05, seed);
      filter.reset(start);
      int& evaluations = search_below > 0 ? searched_evaluations : plain_evaluations;
      const FilterStep step =
          filter.step(peakedAt(target, 3.0, &evaluations), Isometry3d::Identity(), search_below);
      const bool found =
          step.mean_confidence > 0.8 && rotationDistance(step.camera_T_object, target) < 1.5 * kDeg;
      (search_below > 0 ? searched_found : plain_found) += found;
      if (search_below > 0) {
        EXPECT_TRUE(step.searched || found);
      }
    }
  }
  std::printf(
      "found the peak: plain %d of 20, with the wide re-search %d of 20 (%d vs %d evaluations)\n",
      plain_found, searched_found, plain_evaluations, searched_evaluations);
  EXPECT_LE(plain_found, 3);
  EXPECT_GE(searched_found, 6);
  EXPECT_GT(searched_evaluations, plain_evaluations);  // the search costs evaluations
}

TEST(ParticleFilter, AlignmentIsKeptOnlyWhenItScoresBetter) {
  const Isometry3d start = poseAt({0.0, 0.0, 0.0}, {0.0, 0.0, 0.5});
  const Isometry3d target = poseAt({0.0, 0.0, 0.0}, {0.001, 0.0, 0.5});
  ParticleFilterConfig config = smallFilter();
  config.search_iterations = 0;
  const Isometry3d far_away = poseAt({0.5, 0.0, 0.0}, {0.1, 0.0, 0.6});
  int calls = 0;
  for (bool helpful : {true, false}) {
    ParticleFilter filter(config, Eigen::Vector3d::Zero(), 0.05, 3);
    filter.reset(start);
    const FilterStep step =
        filter.step(peakedAt(target), Isometry3d::Identity(), 0.0, [&](Isometry3d& pose) {
          ++calls;
          pose = helpful ? target : far_away;
          return true;
        });
    if (helpful)
      EXPECT_TRUE(step.camera_T_object.isApprox(target, 1e-9));
    else
      EXPECT_GT(rotationDistance(step.camera_T_object, far_away), 0.4);
  }
  EXPECT_EQ(calls, 2);
}

// A configuration file's out-of-range value is reported with the file, the key as the file
// spells it and the range it must lie in (a bare field name or a wrong range sends the user
// looking for a key that does not exist). Both ends of each range are tried.
TEST(TrackerConfig, AnOutOfRangeValueIsRejectedUnderItsYamlKey) {
  const std::filesystem::path dir = test::freshTempDir("tracker_config_ranges");
  struct Case {
    std::string line;     // one key: value line of the file
    std::string message;  // what the error must say
  };
  const std::vector<Case> cases = {
      {"filter_sigma_rotation_deg: 95", "filter_sigma_rotation_deg in [0,90)"},
      {"filter_sigma_rotation_deg: -1", "filter_sigma_rotation_deg in [0,90)"},
      {"filter_sigma_translation_rel: -1", "filter_sigma_translation_rel in [0,10)"},
      {"filter_sigma_min_scale: 2", "filter_sigma_min_scale in [0,1]"},
      {"filter_weight_power: 100", "filter_weight_power in (0,100)"},
      {"filter_weight_power: 0", "filter_weight_power in (0,100)"},
      {"filter_velocity_damping: 1.5", "filter_velocity_damping in [0,1]"},
      {"filter_velocity_damping: -0.1", "filter_velocity_damping in [0,1]"},
      {"camera_edges_spread_levels: 64", "camera_edges_spread_levels 0..63"},
      {"camera_edges_coarse_spread_levels: 60", "camera_edges_coarse_spread_levels 0..59"},
      {"schedule_frame_budget_ms: -1", "schedule_frame_budget_ms in [0,100000)"},
      {"schedule_frame_budget_ms: 100000", "schedule_frame_budget_ms in [0,100000)"},
      {"filter_iterations: 0", "filter_iterations must be 1..20"},
      {"filter_search_drop: 1.5", "filter_search_drop in [0,1]"},
  };
  int index = 0;
  for (const Case& k : cases) {
    const std::string path = (dir / ("bad" + std::to_string(index++) + ".yaml")).string();
    std::ofstream(path) << "%YAML:1.0\n---\n" << k.line << "\n";
    try {
      TrackerConfig::load(path);
      ADD_FAILURE() << "accepted: " << k.line;
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(k.message), std::string::npos) << what;
    }
  }
  // Just inside the ranges loads.
  const std::string fine = (dir / "fine.yaml").string();
  std::ofstream(fine) << "%YAML:1.0\n---\nfilter_weight_power: 99\nfilter_velocity_damping: 1\n"
                         "schedule_frame_budget_ms: 0\n";
  EXPECT_DOUBLE_EQ(TrackerConfig::load(fine).filter.weight_power, 99);
}

}  // namespace
}  // namespace blort
