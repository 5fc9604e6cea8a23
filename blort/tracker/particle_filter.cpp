#include "blort/tracker/particle_filter.h"

#include <algorithm>
#include <cmath>

#include "blort/core/error.h"

namespace blort {

std::vector<int> systematicResample(const std::vector<double>& weights, int count, double u0) {
  std::vector<int> out;
  out.reserve(count);
  double total = 0;
  for (double w : weights) total += std::max(0.0, w);
  if (!(total > 0)) {
    // Degenerate weights: keep the set as it is (cyclically), rather than inventing mass.
    for (int i = 0; i < count; ++i) out.push_back(i % static_cast<int>(weights.size()));
    return out;
  }
  const double step = total / count;
  double target = u0 * step, cumulative = 0;
  size_t j = 0;
  for (int i = 0; i < count; ++i) {
    while (j + 1 < weights.size() && cumulative + std::max(0.0, weights[j]) <= target) {
      cumulative += std::max(0.0, weights[j]);
      ++j;
    }
    out.push_back(static_cast<int>(j));
    target += step;
  }
  return out;
}

ParticleFilter::ParticleFilter(const ParticleFilterConfig& config,
                               const Eigen::Vector3d& object_center, double object_radius,
                               unsigned seed)
    : config_(config), object_center_(object_center), object_radius_(object_radius), rng_(seed) {
  if (!(object_radius > 0)) throw Error("particle filter: object radius must be positive");
  reset(Isometry3d::Identity());
}

void ParticleFilter::setConfig(const ParticleFilterConfig& config) { config_ = config; }

void ParticleFilter::reset(const Isometry3d& camera_T_object) {
  reset(std::vector<Isometry3d>{camera_T_object});
}

void ParticleFilter::reset(const std::vector<Isometry3d>& candidates) {
  if (candidates.empty()) throw Error("reset: no candidate pose");
  for (const Isometry3d& c : candidates)
    if (!isValidTransform(c))
      throw Error("pose is not a valid rigid transform (NaN or non-orthonormal rotation)");
  particles_.resize(config_.particles);
  for (size_t i = 0; i < particles_.size(); ++i)
    particles_[i] = Particle{candidates[i % candidates.size()], 0.0, 1.0, {}};
  estimate_ = candidates.front();
}

void ParticleFilter::resample(int count) {
  std::vector<double> weights(particles_.size());
  for (size_t i = 0; i < particles_.size(); ++i) weights[i] = particles_[i].weight;
  const double u0 = std::uniform_real_distribution<double>(0, 1)(rng_);
  const std::vector<int> picks = systematicResample(weights, count, u0);
  scratch_.resize(count);
  for (int i = 0; i < count; ++i) scratch_[i] = particles_[picks[i]];
  particles_.swap(scratch_);
}

Isometry3d ParticleFilter::applyTwist(const Isometry3d& camera_T_object,
                                      const Eigen::Vector3d& omega,
                                      const Eigen::Vector3d& translation) const {
  // Rotate about the object's centre, expressed in the camera frame, then translate: the noise
  // is then independent of where the model's origin happens to be (a corner, for ViSP's cube).
  const Eigen::Vector3d centre = camera_T_object * object_center_;
  Isometry3d delta = Isometry3d::Identity();
  delta.linear() = so3Exp(omega);
  delta.translation() = centre - delta.linear() * centre + translation;
  return orthonormalized(delta * camera_T_object);
}

Isometry3d ParticleFilter::perturb(const Isometry3d& camera_T_object, double sigma_rotation,
                                   double sigma_translation) {
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Vector3d omega(normal(rng_), normal(rng_), normal(rng_));
  const Eigen::Vector3d delta_t(normal(rng_), normal(rng_), normal(rng_));
  return applyTwist(camera_T_object, omega * sigma_rotation, delta_t * sigma_translation);
}

ParticleFilter::Scored ParticleFilter::refine(const Evaluate& evaluate, const Scored& start,
                                              double n_max) {
  Isometry3d current = start.camera_T_object;
  EdgeScore current_score = start.score;
  double current_c = edgeConfidence(current_score, std::max<double>(n_max, current_score.n));
  double step_r = config_.refine_rotation_deg * M_PI / 180.0;
  double step_t = config_.refine_translation_rel * object_radius_;
  for (int round = 0; round < config_.refine_rounds; ++round) {
    // Six random directions in the (scaled) twist space, each tried both ways: unlike the
    // coordinate axes, random directions also climb ridges that couple rotation and translation.
    hypotheses_.clear();
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int k = 0; k < 6; ++k) {
      Vector6d d;
      for (int j = 0; j < 6; ++j) d(j) = normal(rng_);
      d.normalize();
      for (double sign : {-1.0, 1.0})
        hypotheses_.push_back(applyTwist(current, sign * step_r * std::sqrt(6.0) * d.head<3>(),
                                         sign * step_t * std::sqrt(6.0) * d.tail<3>()));
    }
    evaluate(hypotheses_, scores_, 0.0);
    size_t best = 0;
    double best_c = -1;
    for (size_t i = 0; i < scores_.size(); ++i) {
      const double c = edgeConfidence(scores_[i], std::max<double>(n_max, scores_[i].n));
      if (c > best_c) {
        best_c = c;
        best = i;
      }
    }
    if (best_c > current_c) {
      current = hypotheses_[best];
      current_score = scores_[best];
      current_c = best_c;
    } else {
      step_r *= 0.5;
      step_t *= 0.5;
    }
  }
  return {current, current_score};
}

double ParticleFilter::iterate(const Evaluate& evaluate, const Isometry3d& elite_start,
                               int iterations, double sigma_scale, Particle& best) {
  const double sigma_rotation0 = config_.sigma_rotation_deg * M_PI / 180.0 * sigma_scale;
  const double sigma_translation0 = config_.sigma_translation_rel * object_radius_ * sigma_scale;
  double n_max = 0;
  best = particles_.front();
  for (int r = 0; r < iterations; ++r) {
    resample(config_.particles);
    const double anneal = std::pow(config_.anneal, r);
    hypotheses_.resize(particles_.size());
    for (size_t i = 0; i < particles_.size(); ++i) {
      Particle& p = particles_[i];
      // Elitism: the (predicted) previous estimate enters the first iteration unperturbed and
      // the best hypothesis so far survives each later one, so noise never costs accuracy.
      const bool elite = i == 0;
      if (elite) p.camera_T_object = r == 0 ? elite_start : best.camera_T_object;
      if (!elite) {
        const double c = std::clamp(p.confidence, 0.0, 1.0);
        const double scale =
            anneal * (config_.sigma_min_scale + (1.0 - config_.sigma_min_scale) * (1.0 - c));
        p.camera_T_object =
            perturb(p.camera_T_object, sigma_rotation0 * scale, sigma_translation0 * scale);
      }
      hypotheses_[i] = p.camera_T_object;
    }
    const double coarseness =
        iterations > 1 ? static_cast<double>(iterations - 1 - r) / (iterations - 1) : 0.0;
    evaluate(hypotheses_, scores_, coarseness);
    n_max = 0;
    for (const EdgeScore& s : scores_) n_max = std::max<double>(n_max, s.n);
    size_t best_index = 0;
    for (size_t i = 0; i < particles_.size(); ++i) {
      particles_[i].score = scores_[i];
      particles_[i].confidence = edgeConfidence(scores_[i], n_max);
      particles_[i].weight = std::pow(particles_[i].confidence, config_.weight_power);
      if (particles_[i].weight > particles_[best_index].weight) best_index = i;
    }
    best = particles_[best_index];
  }
  return n_max;
}

ParticleFilter::Scored ParticleFilter::conclude(const Evaluate& evaluate, const Particle& best,
                                                double n_max) {
  std::vector<Isometry3d>& poses = mean_poses_;
  std::vector<double>& weights = mean_weights_;
  poses.resize(particles_.size());
  weights.resize(particles_.size());
  double weight_sum = 0;
  for (size_t i = 0; i < particles_.size(); ++i) {
    poses[i] = particles_[i].camera_T_object;
    weights[i] = particles_[i].weight;
    weight_sum += weights[i];
  }
  // The paper reports the weighted mean; it is smooth but can sit below the best particle when
  // the weights are spread along a weakly observable direction. Start from whichever of the
  // two matches better (same n_max, finest spreading), then refine locally.
  Scored start{best.camera_T_object, best.score};
  if (weight_sum > 0) {
    hypotheses_.assign(1, meanTransform(poses, weights));
    evaluate(hypotheses_, scores_, 0.0);
    if (edgeConfidence(scores_[0], std::max<double>(n_max, scores_[0].n)) >= best.confidence)
      start = {hypotheses_[0], scores_[0]};
  }
  return config_.refine_rounds > 0 ? refine(evaluate, start, n_max) : start;
}

FilterStep ParticleFilter::step(const Evaluate& evaluate, const Isometry3d& prediction,
                                double search_below, const Align& align) {
  for (Particle& p : particles_) p.camera_T_object = prediction * p.camera_T_object;
  const Isometry3d predicted_estimate = orthonormalized(prediction * estimate_);
  Particle best;
  double n_max = iterate(evaluate, predicted_estimate, config_.iterations, 1.0, best);
  const Scored concluded = conclude(evaluate, best, n_max);
  Isometry3d result = concluded.camera_T_object;
  EdgeScore result_score = concluded.score;
  n_max = std::max<double>(n_max, result_score.n);
  Isometry3d aligned = result;
  if (align && align(aligned)) {
    hypotheses_.assign(1, aligned);
    evaluate(hypotheses_, scores_, 0.0);
    n_max = std::max<double>(n_max, scores_[0].n);
    if (edgeConfidence(scores_[0], n_max) > edgeConfidence(result_score, n_max)) {
      result = aligned;
      result_score = scores_[0];
    }
  }
  FilterStep out;
  out.searched = false;
  if (config_.search_iterations > 0 && edgeConfidence(result_score, n_max) < search_below) {
    // The match fell clearly below the object's recent level: the motion probably outran the
    // particles' spread (a burst, or a near-symmetric view flipping). Search again around the
    // result with a much wider spread; keep the new pose only if it matches clearly better
    // under a common n_max.
    const std::vector<Particle> kept = particles_;
    for (Particle& p : particles_) p = Particle{result, 0.0, 1.0, {}};
    Particle wide_best;
    const double wide_n_max =
        iterate(evaluate, result, config_.search_iterations, config_.search_scale, wide_best);
    Isometry3d candidate =
        conclude(evaluate, wide_best, std::max(n_max, wide_n_max)).camera_T_object;
    if (align) align(candidate);  // as the regular result was
    hypotheses_.assign(1, candidate);
    evaluate(hypotheses_, scores_, 0.0);
    const double common = std::max({n_max, wide_n_max, static_cast<double>(result_score.n),
                                    static_cast<double>(scores_[0].n)});
    out.searched = true;
    if (edgeConfidence(scores_[0], common) >
        edgeConfidence(result_score, common) + config_.search_margin) {
      result = candidate;
      result_score = scores_[0];
      n_max = common;
    } else {
      particles_ = kept;
    }
  }
  double max_weight = 0;
  for (const Particle& p : particles_) max_weight = std::max(max_weight, p.weight);
  out.camera_T_object = result;
  out.n_max = n_max;
  out.mean_confidence = edgeConfidence(result_score, out.n_max);
  // The reported pose joins the set as its heaviest member, so the next frame starts from it.
  particles_.front() = Particle{out.camera_T_object, out.mean_confidence,
                                std::max(max_weight, 1e-300), result_score};
  estimate_ = out.camera_T_object;
  return out;
}

void ParticleFilter::adopt(const Isometry3d& camera_T_object, double confidence) {
  if (!isValidTransform(camera_T_object))
    throw Error("adopt: pose is not a valid rigid transform (NaN or non-orthonormal rotation)");
  double max_weight = 0;
  for (const Particle& p : particles_) max_weight = std::max(max_weight, p.weight);
  particles_.front() = Particle{camera_T_object, confidence, std::max(max_weight, 1e-300), {}};
  estimate_ = camera_T_object;
}

}  // namespace blort
