#pragma once
// Tracker configuration, in the paper's terms, loadable from / savable to YAML.
#include <string>

#include "blort/imgproc/edges.h"
#include "blort/tracker/flow_motion.h"
#include "blort/tracker/likelihood.h"

namespace blort {

/// Parameters of the iterative particle filter (paper §4.2 / BLORT §IV-B).
struct ParticleFilterConfig {
  int iterations = 4;   ///< R: "recursions" of importance evaluation + resampling per frame
  int particles = 200;  ///< N: particles per iteration (4x200: blort_eval quick suite
                        ///< 66% vs 53% for 3x100, 25 ms/frame at 0.35 m on 2 cores)
  double sigma_rotation_deg = 2.5;  ///< rotation noise n(sigma) of the first iteration (degrees;
                                    ///< blort_eval sweep: larger sigmas only add jitter)
  double sigma_translation_rel = 0.08;  ///< translation noise as a fraction of the object's
                                        ///< bounding radius (m_w of the paper: object size)
  double anneal = 0.55;           ///< sigma factor per iteration (rotation and translation alike)
  double sigma_min_scale = 0.35;  ///< sigma(c) = sigma * (min + (1-min) * (1-c)), c = prior
                                  ///< confidence of the particle: confident particles move less
  /// Motion model applied to the particles before the first iteration: "static" (the paper's
  /// zero-order model: static + noise) or "constant-velocity" (the last inter-frame motion,
  /// damped by velocity_damping, about the object's centre).
  std::string motion_model = "constant-velocity";  // blort_eval: +8..16 points over "static"
  /// Fraction of the last frame's motion that is predicted. blort_eval full suite (search_drop
  /// 0.85): 0.6 / 0.7 / 0.85: 89.8 / 94.4 / 92.3% (more runs away after a burst or a false
  /// re-search, less lags the smooth motion).
  double velocity_damping = 0.7;
  double weight_power = 30.0;  ///< p in w = c^p: convergence speed (sharper peak)
  /// After the particle iterations, rounds of a deterministic +-step search along the six twist
  /// axes around the weighted mean (not in the paper: the mean of a few hundred samples is
  /// noisy along weakly observable directions such as depth; a local search on the same
  /// likelihood removes most of that noise for 12 evaluations per round). 0 disables.
  int refine_rounds = 10;
  double refine_rotation_deg = 0.6;      ///< initial rotation step of the refinement (degrees)
  double refine_translation_rel = 0.02;  ///< initial translation step (fraction of radius)
  /// Wide re-search (not in the paper): when a step's confidence falls below search_drop times
  /// the object's running GOOD level (a motion burst or a blurred frame threw the particles
  /// off), search_iterations more iterations start around the result with sigmas times
  /// search_scale; the new pose wins only with a confidence at least search_margin higher
  /// under a common n_max. 0 iterations disables. Trigger, blort_eval full / holdout / quick
  /// suites with the spin search in: drop 0.75: 92.6 / 96.9 / 90.4%, 0.85: 94.4 / 97.0 / 93.7%
  /// (full paired +1.8, 95% interval +0.5..+3.3; a slid estimate is caught before it is out of
  /// the search's reach, lost frames 75 -> 1), 0.88: 94.2 / 94.7 / 93.8%, 0.92: 92.9% (full;
  /// under occlusion the frequent searches let the estimate wander).
  int search_iterations = 3;
  double search_scale = 4.0;
  double search_drop = 0.85;
  double search_margin = 0.01;
  /// While the confidence stays low after a search, the next one waits this many frames, so a
  /// lost or occluded object costs about 1/(1+cooldown) of a search per frame.
  int search_cooldown_frames = 4;
  /// Spin search (not in the paper): for a rotationally symmetric mesh (rotationalSymmetryAxis),
  /// whose geometry does not change as it turns about its axis, each frame's result is also
  /// tried turned about that axis by every spin_search_step_deg up to +-spin_search_deg (then
  /// half a step either side of the best), all scored by Likelihood::evaluateViewCorrected so
  /// that poses far from the representative view are not penalised. A turn wins with a
  /// confidence at least spin_search_margin higher that is also at least spin_search_level
  /// times the object's running GOOD confidence (while an occluder hides the print, the best of
  /// several poor turns is noise). Only the print tells the spin, and a burst about the axis
  /// otherwise slides it for good. 0 disables; backends without view-corrected scores skip it.
  double spin_search_deg = 24.0;
  double spin_search_step_deg = 1.5;
  double spin_search_margin = 0.003;
  double spin_search_level = 0.9;
};

/// Thresholds of the quality / state machine, on the smoothed edge confidence at the mean pose.
struct QualityConfig {
  double smoothing = 0.3;         ///< alpha of the exponential smoothing of the confidence
  double good_confidence = 0.45;  ///< quality GOOD at or above
  double fair_confidence = 0.28;  ///< quality FAIR at or above, BAD below
  double occluded_drop = 0.65;    ///< OCCLUDED when confidence < drop * running GOOD level
  double lost_confidence = 0.18;  ///< LOST when below this for `lost_frames` frames ...
  /// ... or below this fraction of the running GOOD level (on a cluttered background a vanished
  /// object still scores ~0.2 from chance edges, above any fixed threshold that heavy occlusion
  /// does not also reach; relative to what the object scored while seen it is ~0.3) ...
  double lost_drop = 0.4;
  int lost_frames = 8;           ///< ... consecutive frames
  double lost_motion_rel = 1.5;  ///< ... or the mean jumps by more than this many object radii
  /// ... or, while OCCLUDED or BAD, the mean wanders farther than this many object radii from
  /// the last pose that was OK and not BAD (0 disables). A track that has lost its object drifts
  /// over the clutter and can settle on it with a GOOD score, never reaching the LOST level. A
  /// LOST track leaves LOST on a GOOD match within this distance of that pose, or elsewhere only
  /// after `lost_frames` consecutive GOOD frames: time for a recogniser to re-initialise it.
  double lost_drift_rel = 2.0;
};

/// Per-face choice between texture and geometry edges (the paper's Fig. 5 decision).
struct EdgeSourceConfig {
  double texture_max_angle_deg = 70.0;  ///< faces seen more obliquely use geometry edges
  /// The same limit for the facets of a curved surface (a cylinder's side, found from folds of
  /// at most 30 deg between neighbouring faces). Its facet borders are no edges of the real
  /// object, so near the silhouette the print is the only evidence of the spin, and a box's
  /// thin grazing side is better drawn by its creases. blort_eval full suite, one limit for all
  /// faces: 70 deg 94.4%, 85 deg 94.4% (cylinders +2.0, boxes -2.0 points); 70 and 85 for
  /// curved facets: 96.1% (cylinders 94.0 -> 97.5%, paired +3.5, 95% interval +2.0..+5.4;
  /// holdout 97.0 -> 97.2%, quick 93.7 -> 97.8%).
  double texture_max_angle_curved_deg = 85.0;
  double texture_min_confidence = 0.2;  ///< below this smoothed confidence, geometry edges only
  double capture_max_angle_deg = 60.0;  ///< texture capture only on faces seen within this angle
  int capture_atlas_size = 1024;        ///< texels per side of the captured texture atlas
};

/// Particle scheduling across the objects of one tracker (BLORT §VI: "the number of particles
/// can be changed dynamically for each object while tracking to e.g. maintain a given frame
/// rate"). With a frame budget, each frame's particles per iteration are shared out by priority
///   p = base_priority + (1 - c) + motion_weight * (|dt| / radius + |dtheta|)
/// (c: smoothed confidence, dt, dtheta: the object's last inter-frame motion in metres and
/// radians), using each object's measured cost per particle, so that moving or uncertain
/// objects get many particles and static, confident ones a few.
struct ScheduleConfig {
  double frame_budget_ms = 0;   ///< target time of one track() call (ms); 0 = off: every object
                                ///< uses filter_particles
  int min_particles = 20;       ///< per iteration and object, however static and confident
  int max_particles = 1500;     ///< per iteration and object
  double base_priority = 0.25;  ///< priority every object has
  double motion_weight = 10.0;  ///< priority per object radius (or radian) moved per frame
};

/// Everything a Tracker needs; defaults are the robust real-time setting.
struct TrackerConfig {
  ParticleFilterConfig filter;
  AlignmentParams alignment;  ///< edge alignment after the particle iterations
                              ///< (iterations 0 disables)
  /// Optical-flow measurement of each object's inter-frame motion, the prediction of the
  /// particles in place of the motion model's extrapolation where it succeeds (not in the
  /// paper; FlowMotion). An external motion model (Tracker::setMotionModel) is never replaced.
  FlowConfig flow;
  ScheduleConfig schedule;
  QualityConfig quality;
  EdgeSourceConfig edge_source;
  /// Camera image edge chain (spread over K levels). min_gradient 0.015 rather than the
  /// chain's generic 0.03: a dim frame (gain 0.5) scales every gradient down, and at 0.03 the
  /// fine print and cap rings of small or dimly lit objects fell below the threshold while
  /// the outline stayed; the estimate then slid along the directions only the print
  /// determines. Evaluation suites, vs 0.03: full 86.0 -> 89.7% (paired +3.8, 95% interval
  /// +0.7..+7.0; light 84.3 -> 93.5%), holdout 89.1 -> 95.7%, quick 88.1 -> 94.9%; 0.02 gave
  /// 88.8 / 95.7 / 94.6%. Same ms/frame (measured side by side on the holdout suite).
  EdgeParams camera_edges{1.0, 0.015f};
  EdgeParams model_edges{1.0, 0.04f, 0, 1.0f};  ///< rendered model edge chain (thin, no spread)
  int max_model_edge_points = 2500;  ///< edge-texture samples per object and frame (CPU backend)
  /// Weight of one explicit geometry-edge sample (silhouette / crease, one per projected pixel)
  /// relative to a texture-edge sample; 0 takes geometry edges from the rendered view only.
  double geometry_edge_weight = 1.0;
  /// Likelihood evaluation backend: "auto" | "cpu" | "gl" (tile atlas) | "gl-samples" (compute
  /// shader); see chooseLikelihoodBackend.
  std::string backend = "auto";
  std::string gl_backend = "auto";  ///< "auto" | "egl-device" | "egl-surfaceless" | "osmesa"
  /// GL backend: largest particle tile side (pixels) at full resolution; a larger projection
  /// is evaluated in a camera scaled down to fit (GlLikelihoodOptions::max_tile_px). 0: 128 on
  /// software rasterisers, whose cost is the fragments, 512 on GPUs. Scaling costs accuracy:
  /// quick suite at 0.35 m (objects 150-250 px, 60 frames, llvmpipe) 94.2% within 5 cm / 5 deg
  /// and median 1.44 mm / 1.02 deg at 128, 98.3% and 0.33 mm / 0.24 deg unscaled.
  int gl_max_tile_px = 0;
  unsigned seed = 42;  ///< random seed of the particle noise (reproducible runs)

  /// Reads a YAML file written by save() (any subset of keys; others keep defaults).
  static TrackerConfig load(const std::string& path);
  void save(const std::string& path) const;
  /// Throws blort::Error on out-of-range values.
  void validate() const;
};

/// Parses "RxN" (e.g. "3x100") into iterations and particles; throws blort::Error otherwise.
void parseParticleBudget(const std::string& text, ParticleFilterConfig& filter);

}  // namespace blort
