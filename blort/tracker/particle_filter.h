#pragma once
// Iterative particle filter over camera_T_object (paper §4.2, "Iterative Particle Filtering").
#include <functional>
#include <random>
#include <vector>

#include "blort/core/se3.h"
#include "blort/tracker/config.h"
#include "blort/tracker/likelihood.h"

namespace blort {

/// One pose hypothesis with its confidence c and importance weight w = c^p.
struct Particle {
  Isometry3d camera_T_object = Isometry3d::Identity();
  double confidence = 0;
  double weight = 1;
  EdgeScore score;  ///< m and n of its last evaluation (the finest spreading after a step)
};

/// Result of one filter step.
struct FilterStep {
  Isometry3d camera_T_object;  ///< weighted mean of the final iteration
  double mean_confidence;      ///< c of the mean pose against the final n_max
  double n_max;                ///< max n over the final particle set
  bool searched = false;       ///< the wide re-search ran this step (see ParticleFilterConfig)
};

/// Particle set of one object and the per-frame resample / perturb / evaluate loop.
class ParticleFilter {
 public:
  /// object_center: centre of the object's bounds in the object frame (rotations perturb about
  /// it, not about the model origin). object_radius in metres scales translation noise.
  ParticleFilter(const ParticleFilterConfig& config, const Eigen::Vector3d& object_center,
                 double object_radius, unsigned seed);

  /// Resets the distribution to a single pose (all particles equal, confidence 0).
  void reset(const Isometry3d& camera_T_object);
  /// Resets the distribution to several candidate poses (particles shared round-robin, the
  /// first candidate is the estimate and the elite): the next step's likelihood decides among
  /// them, as resampling concentrates the particles on the best-matching one. Throws on an
  /// empty list or an invalid pose.
  void reset(const std::vector<Isometry3d>& candidates);

  /// Evaluation callback: scores for a set of hypotheses; coarseness 1 for the first iteration
  /// down to 0 for the last one and the refinement (see Likelihood::setCoarseness).
  using Evaluate = std::function<void(const std::vector<Isometry3d>&, std::vector<EdgeScore>&,
                                      double coarseness)>;

  /// R iterations of resampling with replacement (systematic), Gaussian perturbation in se(3)
  /// with sigma scaled by each particle's prior confidence and annealed per iteration, and
  /// importance evaluation. `prediction` moves the prior before the first iteration (motion
  /// model); identity for the paper's zero-order model.
  /// When the result's confidence is below `search_below`, a wide re-search follows
  /// (ParticleFilterConfig::search_*); 0 never searches.
  /// Optional deterministic refinement of one pose in place (edge alignment); false = no change.
  using Align = std::function<bool(Isometry3d&)>;
  FilterStep step(const Evaluate& evaluate, const Isometry3d& prediction = Isometry3d::Identity(),
                  double search_below = 0.0, const Align& align = Align());

  /// Replaces the last step's result by a pose found outside the filter (its confidence c under
  /// the filter's likelihood): it becomes the estimate and the heaviest particle, as step()'s
  /// own result would.
  void adopt(const Isometry3d& camera_T_object, double confidence);

  const std::vector<Particle>& particles() const { return particles_; }
  const ParticleFilterConfig& config() const { return config_; }
  void setConfig(const ParticleFilterConfig& config);

 private:
  void resample(int count);
  /// `iterations` rounds of resample / perturb (sigmas times sigma_scale, annealed) / evaluate,
  /// with `elite_start` unperturbed in the first; returns n_max of the last round.
  double iterate(const Evaluate& evaluate, const Isometry3d& elite_start, int iterations,
                 double sigma_scale, Particle& best);
  /// A pose with its score at the finest spreading.
  struct Scored {
    Isometry3d camera_T_object;
    EdgeScore score;
  };
  /// The better of the weighted mean and the best particle (scored in the last iteration, at
  /// the finest spreading), refined locally.
  Scored conclude(const Evaluate& evaluate, const Particle& best, double n_max);
  /// Local +-step search on the likelihood around `start` (see ParticleFilterConfig). The
  /// scores travel with the poses, so no pose is evaluated twice: on a GPU backend every
  /// evaluation is a dispatch, and the refinement's are small.
  Scored refine(const Evaluate& evaluate, const Scored& start, double n_max);
  /// Applies a twist [omega; t] to camera_T_object: rotation about the object's centre, then a
  /// translation, both in the camera frame.
  Isometry3d applyTwist(const Isometry3d& camera_T_object, const Eigen::Vector3d& omega,
                        const Eigen::Vector3d& translation) const;
  Isometry3d perturb(const Isometry3d& camera_T_object, double sigma_rotation,
                     double sigma_translation);

  ParticleFilterConfig config_;
  Eigen::Vector3d object_center_;
  double object_radius_;
  std::mt19937 rng_;
  std::vector<Particle> particles_;
  Isometry3d estimate_ = Isometry3d::Identity();  // last reported pose (or the reset pose)
  // Scratch buffers reused every frame (no per-frame allocation once warmed up).
  std::vector<Particle> scratch_;
  std::vector<Isometry3d> hypotheses_;
  std::vector<EdgeScore> scores_;
  std::vector<Isometry3d> mean_poses_;
  std::vector<double> mean_weights_;
};

/// Systematic (low-variance) resampling: indices of `count` draws proportional to weights.
/// Exposed for tests. u0 in [0,1) is the single random offset.
std::vector<int> systematicResample(const std::vector<double>& weights, int count, double u0);

}  // namespace blort
