#include "blort/tracker/tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "blort/core/error.h"
#include "blort/gl/context.h"
#include "blort/gl/renderer.h"
#include "blort/imgproc/edges.h"
#include "blort/tracker/aligned_gl_likelihood.h"
#include "blort/tracker/cpu_likelihood.h"
#include "blort/tracker/gl_likelihood.h"
#include "blort/tracker/gl_sample_likelihood.h"
#include "blort/tracker/particle_filter.h"
#include "blort/tracker/texture_capture.h"

namespace blort {

const char* toString(Quality quality) {
  switch (quality) {
    case Quality::Good:
      return "GOOD";
    case Quality::Fair:
      return "FAIR";
    case Quality::Bad:
      return "BAD";
  }
  return "?";
}

const char* toString(TrackState state) {
  switch (state) {
    case TrackState::Ok:
      return "OK";
    case TrackState::Occluded:
      return "OCCLUDED";
    case TrackState::Lost:
      return "LOST";
  }
  return "?";
}

namespace {

/// camera_T_object turned by `angle` (radians) about the object's symmetry axis.
Isometry3d turnedAbout(const SymmetryAxis& axis, const Isometry3d& camera_T_object, double angle) {
  const Eigen::Vector3d point = axis.point.cast<double>();
  Isometry3d spin = Isometry3d::Identity();
  spin.linear() = Eigen::AngleAxisd(angle, axis.direction.cast<double>()).toRotationMatrix();
  spin.translation() = point - spin.linear() * point;
  return orthonormalized(camera_T_object * spin);
}

/// The largest n among scores, at least n_max: the common n_max under which they compare.
double commonNmax(const std::vector<EdgeScore>& scores, double n_max) {
  for (const EdgeScore& s : scores) n_max = std::max<double>(n_max, s.n);
  return n_max;
}

/// Index of the highest confidence among scores under their common n_max (at least n_max).
size_t bestScore(const std::vector<EdgeScore>& scores, double n_max) {
  n_max = commonNmax(scores, n_max);
  size_t best = 0;
  for (size_t i = 1; i < scores.size(); ++i)
    if (edgeConfidence(scores[i], n_max) > edgeConfidence(scores[best], n_max)) best = i;
  return best;
}

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// Pose evaluations of one filter step with `particles` per iteration: the iterations, the
/// weighted mean, the local refinement (12 per round) and the final score.
/// Turns per side of the spin search (ParticleFilterConfig::spin_search_deg).
int spinSearchSteps(const ParticleFilterConfig& filter) {
  return std::max(
      1, static_cast<int>(std::lround(filter.spin_search_deg / filter.spin_search_step_deg)));
}

/// Pose evaluations of one step: particle iterations, refinement, the final comparisons and,
/// for a symmetric object, the spin search's sweep and its two finer turns.
double evaluationsPerStep(const ParticleFilterConfig& filter, int particles, bool spin_search) {
  const double spin =
      spin_search && filter.spin_search_deg > 0 ? 2.0 * spinSearchSteps(filter) + 3.0 : 0.0;
  return static_cast<double>(filter.iterations) * particles + 12.0 * filter.refine_rounds + 3.0 +
         spin;
}

}  // namespace

/// Everything the tracker knows about one object.
struct TrackedModel {
  TrackedModel(const Mesh& m, const ParticleFilter& f)
      : mesh(m),
        filter(f),
        radius(m.boundingRadius()),
        curved_faces(facesOnCurvedSurface(m, kCurvedFoldDeg * M_PI / 180.0)) {}
  /// Largest fold between neighbouring facets of one curved surface: a cylinder of more than 12
  /// segments (folds under 30 deg; 12 is the borderline) is curved, a box (90 deg) is not.
  static constexpr double kCurvedFoldDeg = 30.0;
  Mesh mesh;
  std::unique_ptr<gl::MeshRenderer> renderer;
  ParticleFilter filter;
  CaptureState capture;
  ObjectEstimate estimate;
  Isometry3d previous_camera_T_object = Isometry3d::Identity();  // estimate one frame earlier
  bool has_previous = false;
  int likelihood_id = -1;
  double radius = 0;
  double good_level = 0;  // running confidence level while GOOD, reference for OCCLUDED
  int low_frames = 0;     // consecutive frames under the LOST confidence
  int good_frames = 0;    // consecutive frames of quality GOOD
  std::optional<Eigen::Vector3d>
      confirmed_position;  // translation of the last OK, not BAD estimate
  bool has_pose = false;
  bool fresh_pose = true;  // set by setPose: the next frame is the first after (re)initialisation
  std::shared_ptr<MotionModel> motion;    // prediction step (config's built-in or external)
  double ms_per_evaluation = 0;           // measured filter cost per pose evaluation (scheduling)
  int search_cooldown = 0;                // frames until the next wide re-search may run
  std::optional<SymmetryAxis> spin_axis;  // rotational symmetry of the mesh (spin search)
  std::vector<bool> curved_faces;         // facets of a curved surface (EdgeSourceConfig)
  std::unique_ptr<FlowMotion> flow;       // optical-flow motion measurement (TrackerConfig::flow)
  bool external_motion = false;           // motion set by setMotionModel: flow never replaces it
};

LikelihoodBackend chooseLikelihoodBackend(const TrackerConfig& config, const gl::Context& context) {
  if (config.backend == "cpu") return LikelihoodBackend::Cpu;
  if (config.backend == "gl") return LikelihoodBackend::GlAtlas;
  if (config.backend == "gl-samples") return LikelihoodBackend::GlSamples;
  return context.isSoftware() ? LikelihoodBackend::Cpu : LikelihoodBackend::GlSamples;
}

GlLikelihoodOptions glLikelihoodOptions(const TrackerConfig& config, const gl::Context& context) {
  GlLikelihoodOptions options;
  if (config.gl_max_tile_px > 0)
    options.max_tile_px = config.gl_max_tile_px;
  else  // fragments are the cost on a software rasteriser, and nearly free on a GPU
    options.max_tile_px = context.isSoftware() ? 128 : 512;
  return options;
}

struct Tracker::Impl {
  Camera camera;
  TrackerConfig config;
  std::unique_ptr<gl::Context> context;
  Undistorter undistorter;
  std::unique_ptr<Likelihood> likelihood;
  std::vector<std::unique_ptr<TrackedModel>> models;
  cv::Mat last_frame;  // undistorted BGR of the last track() call
  StageTimes times;
  FlowFrame flow_previous, flow_current;  // the last and this frame as the flow sees them
  long frame_index = 0;                   // frames tracked so far
  double fixed_ms = 0;  // measured per-frame cost outside the filters (scheduling)
  struct SpinScratch {  // searchSpin's buffers, reused every frame
    std::vector<double> angles;
    std::vector<Isometry3d> poses;
    std::vector<EdgeScore> scores, batch;
  } spin_scratch;

  /// The spin search (ParticleFilterConfig::spin_search_deg): tries the step's result turned
  /// about the mesh's symmetry axis under view-corrected scores and moves the filter to a
  /// clearly better turn. The step's confidence is raised by the gain, since the standard score
  /// of a turned pose carries the representative view's pull the comparison avoids.
  void searchSpin(TrackedModel& m, FilterStep& step) {
    const auto t_eval = Clock::now();
    const SymmetryAxis& axis = *m.spin_axis;
    // Scratch kept across frames: the search runs every frame, so it allocates only once.
    std::vector<double>& angles = spin_scratch.angles;
    std::vector<EdgeScore>& scores = spin_scratch.scores;
    angles.clear();
    scores.clear();
    // Scores the turns angles[first..] and appends them to scores.
    auto score = [&](size_t first) {
      std::vector<Isometry3d>& poses = spin_scratch.poses;
      poses.clear();
      for (size_t i = first; i < angles.size(); ++i)
        poses.push_back(turnedAbout(axis, step.camera_T_object, angles[i]));
      std::vector<EdgeScore>& batch = spin_scratch.batch;
      if (!likelihood->evaluateViewCorrected(m.likelihood_id, poses, batch)) return false;
      scores.insert(scores.end(), batch.begin(), batch.end());
      return true;
    };
    // The score is sharply peaked in the spin (the print moves about a pixel per degree at
    // 0.4 m), so the range is swept in small steps, then half a step either side of the best.
    const double range = config.filter.spin_search_deg * M_PI / 180.0;
    const int steps = spinSearchSteps(config.filter);
    const double step_rad = range / steps;
    angles.push_back(0.0);
    for (int k = 1; k <= steps; ++k) angles.insert(angles.end(), {-k * step_rad, k * step_rad});
    likelihood->setCoarseness(0.0);
    if (!score(0)) return;
    size_t best = bestScore(scores, step.n_max);
    if (best != 0) {
      const double centre = angles[best];
      angles.insert(angles.end(), {centre - step_rad / 2, centre + step_rad / 2});
      score(scores.size());
      best = bestScore(scores, step.n_max);
    }
    times.evaluate += msSince(t_eval);
    const double n_max = commonNmax(scores, step.n_max);
    const double best_c = edgeConfidence(scores[best], n_max);
    const double gain = best_c - edgeConfidence(scores[0], n_max);
    // A turn must also match as well as the object does when tracked well: while an occluder
    // or a shadow hides the print, the best of several poor turns is noise.
    if (best == 0 || gain < config.filter.spin_search_margin ||
        best_c < config.filter.spin_search_level * m.good_level)
      return;
    step.camera_T_object = turnedAbout(axis, step.camera_T_object, angles[best]);
    step.mean_confidence = std::min(1.0, step.mean_confidence + gain);
    m.filter.adopt(step.camera_T_object, step.mean_confidence);
  }

  /// Shares the frame budget out as particles per object (ScheduleConfig); until an object's
  /// cost is measured it keeps filter.particles.
  void scheduleParticles() {
    const ScheduleConfig& s = config.schedule;
    std::vector<double> priority(models.size(), 0.0);
    double priority_sum = 0;
    for (size_t i = 0; i < models.size(); ++i) {
      const TrackedModel& m = *models[i];
      if (!m.has_pose) continue;
      double motion = 0;
      if (m.has_previous) {
        const Eigen::Vector3d c = m.mesh.boundingCenter().cast<double>();
        motion =
            (m.estimate.camera_T_object * c - m.previous_camera_T_object * c).norm() / m.radius +
            rotationDistance(m.estimate.camera_T_object, m.previous_camera_T_object);
      }
      const double uncertainty =
          m.fresh_pose ? 1.0 : 1.0 - std::clamp(m.estimate.confidence, 0.0, 1.0);
      priority[i] = s.base_priority + uncertainty + s.motion_weight * motion;
      priority_sum += priority[i];
    }
    const double available = std::max(0.0, s.frame_budget_ms - fixed_ms);
    for (size_t i = 0; i < models.size(); ++i) {
      TrackedModel& m = *models[i];
      if (!m.has_pose || m.ms_per_evaluation <= 0 || priority_sum <= 0) continue;
      const double share_ms = available * priority[i] / priority_sum;
      ParticleFilterConfig filter = m.filter.config();
      const double evaluations =
          share_ms / m.ms_per_evaluation - evaluationsPerStep(filter, 0, m.spin_axis.has_value());
      filter.particles = std::clamp(static_cast<int>(evaluations / filter.iterations),
                                    s.min_particles, s.max_particles);
      m.filter.setConfig(filter);
    }
  }

  Impl(const Camera& cam, const TrackerConfig& cfg) : camera(cam), config(cfg), undistorter(cam) {
    config.validate();
    context = gl::Context::create(gl::parseBackend(config.gl_backend));
    auto cpuLikelihood = [&] {
      return std::make_unique<CpuLikelihood>(camera, config.camera_edges, config.model_edges,
                                             config.max_model_edge_points,
                                             static_cast<float>(config.geometry_edge_weight));
    };
    LikelihoodBackend backend = chooseLikelihoodBackend(config, *context);
    gl::ScopedCurrent current(*context);
    if (backend == LikelihoodBackend::GlSamples) {
      try {
        likelihood = std::make_unique<GlSampleLikelihood>(*context, cpuLikelihood());
      } catch (const Error&) {
        if (config.backend != "auto") throw;
        backend = LikelihoodBackend::GlAtlas;  // no compute shaders: the atlas needs GL 3.3 only
      }
    }
    if (backend == LikelihoodBackend::GlAtlas) {
      auto gl_likelihood =
          std::make_unique<GlLikelihood>(*context, camera, config.camera_edges, config.model_edges,
                                         glLikelihoodOptions(config, *context));
      // The edge alignment lives in the CPU backend only (per-sample model edges).
      if (config.alignment.iterations > 0)
        likelihood =
            std::make_unique<AlignedGlLikelihood>(std::move(gl_likelihood), cpuLikelihood());
      else
        likelihood = std::move(gl_likelihood);
    }
    if (backend == LikelihoodBackend::Cpu) likelihood = cpuLikelihood();
  }

  TrackedModel& model(int id) {
    if (id < 0 || id >= static_cast<int>(models.size()))
      throw Error("no object with id " + std::to_string(id));
    return *models[id];
  }

  cv::Rect cameraRoi() const {
    cv::Rect roi;
    for (const auto& m : models) {
      if (!m->has_pose) continue;
      const cv::Rect r =
          gl::MeshRenderer::projectedBounds(m->mesh, camera, m->estimate.camera_T_object, 0);
      // Room for the particles' spread: a good fraction of the object's size plus a few pixels.
      const int margin = static_cast<int>(0.4 * std::max(r.width, r.height)) + 24;
      const cv::Rect grown(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin);
      roi = roi.area() ? (roi | grown) : grown;
    }
    return roi & cv::Rect(0, 0, camera.width(), camera.height());
  }

  gl::ShadingOptions shadingFor(const TrackedModel& m) const {
    gl::ShadingOptions shading;
    const std::vector<double> cosine = faceViewCosines(m.mesh, m.estimate.camera_T_object);
    const double min_cosine = std::cos(config.edge_source.texture_max_angle_deg * M_PI / 180.0);
    const double min_cosine_curved =
        std::cos(config.edge_source.texture_max_angle_curved_deg * M_PI / 180.0);
    // Fig. 5 decision: texture edges on textured faces seen frontally enough while tracking is
    // confident; geometry edges otherwise.
    const bool confident =
        m.fresh_pose || m.estimate.confidence >= config.edge_source.texture_min_confidence;
    shading.use_texture.resize(m.mesh.faceCount());
    for (size_t f = 0; f < m.mesh.faceCount(); ++f) {
      const double limit = m.curved_faces[f] ? min_cosine_curved : min_cosine;
      shading.use_texture[f] = m.mesh.face_textured[f] && confident && cosine[f] >= limit;
    }
    return shading;
  }

  /// The object's motion model (built-in static / constant-velocity, or an external predictor
  /// set with setMotionModel) predicts the motion over this frame; invalid results throw.
  Isometry3d predictMotion(TrackedModel& m) const {
    MotionHistory history;
    history.object = m.estimate.id;
    history.frame = frame_index;
    history.camera_T_object = m.estimate.camera_T_object;
    history.previous_camera_T_object = m.previous_camera_T_object;
    history.has_previous = m.has_previous;
    history.lost = m.estimate.state == TrackState::Lost;
    history.object_centre = m.mesh.boundingCenter().cast<double>();
    const Isometry3d delta = m.motion->predict(history);
    if (!isValidTransform(delta))
      throw Error("motion model '" + m.motion->name() +
                  "' returned an invalid transform for object " + std::to_string(m.estimate.id));
    return delta;
  }

  /// The motion over this frame measured by optical flow (TrackerConfig::flow), when the last
  /// estimate is on the object in the previous frame and the flow determines the pose.
  std::optional<Isometry3d> measuredMotion(TrackedModel& m, const Isometry3d& predicted) const {
    if (!m.flow || m.external_motion || m.fresh_pose || m.estimate.state == TrackState::Lost ||
        flow_previous.pyramid.empty() || flow_current.pyramid.empty())
      return std::nullopt;
    const Isometry3d& last = m.estimate.camera_T_object;
    const auto measured = m.flow->measure(flow_previous, flow_current, last, predicted * last);
    if (!measured) return std::nullopt;
    return orthonormalized(*measured * last.inverse());
  }

  /// The frame's prediction: the flow's where it measures one (TrackerConfig::flow), else the
  /// motion model's. With FlowConfig::check_edges the flow's is taken only where it matches the
  /// new frame's edges at least as well as the model's: tracks of an occluder or of clutter
  /// inside the silhouette can outnumber the object's own, and the edges decide then (both
  /// scored view-corrected, without the representative view's pull towards either). Leaves the
  /// representative view set at the returned prediction.
  Isometry3d choosePrediction(TrackedModel& m, const gl::ShadingOptions& shading) {
    const Isometry3d model_delta = predictMotion(m);
    const Isometry3d& last = m.estimate.camera_T_object;
    const auto flow_delta = measuredMotion(m, model_delta);
    if (!flow_delta) {
      likelihood->setRepresentative(m.likelihood_id, model_delta * last, shading);
      return model_delta;
    }
    likelihood->setRepresentative(m.likelihood_id, *flow_delta * last, shading);
    if (!config.flow.check_edges) return *flow_delta;
    std::vector<Isometry3d>& poses = spin_scratch.poses;
    std::vector<EdgeScore>& scores = spin_scratch.batch;
    poses.assign({*flow_delta * last, model_delta * last});
    likelihood->setCoarseness(0.0);
    if (!likelihood->evaluateViewCorrected(m.likelihood_id, poses, scores))
      likelihood->evaluate(m.likelihood_id, poses, scores);
    const double n_max = commonNmax(scores, 0.0);
    if (edgeConfidence(scores[0], n_max) >= edgeConfidence(scores[1], n_max)) return *flow_delta;
    likelihood->setRepresentative(m.likelihood_id, model_delta * last, shading);
    return model_delta;
  }

  void updateState(TrackedModel& m, const FilterStep& step) {
    const QualityConfig& q = config.quality;
    ObjectEstimate& e = m.estimate;
    const double jump =
        (step.camera_T_object.translation() - e.camera_T_object.translation()).norm();
    e.raw_confidence = step.mean_confidence;
    e.confidence = m.fresh_pose
                       ? step.mean_confidence
                       : q.smoothing * step.mean_confidence + (1 - q.smoothing) * e.confidence;
    m.previous_camera_T_object = e.camera_T_object;
    m.has_previous = !m.fresh_pose || m.has_previous;
    e.camera_T_object = step.camera_T_object;
    e.quality = e.confidence >= q.good_confidence   ? Quality::Good
                : e.confidence >= q.fair_confidence ? Quality::Fair
                                                    : Quality::Bad;
    if (e.quality == Quality::Good)
      m.good_level =
          m.good_level > 0 ? 0.95 * m.good_level + 0.05 * e.raw_confidence : e.raw_confidence;
    const double lost_below = std::max(q.lost_confidence, q.lost_drop * m.good_level);
    m.low_frames = e.raw_confidence < lost_below ? m.low_frames + 1 : 0;
    m.good_frames = e.quality == Quality::Good ? m.good_frames + 1 : 0;
    const bool jumped = !m.fresh_pose && jump > q.lost_motion_rel * m.radius;
    const bool drifted = q.lost_drift_rel > 0 && m.confirmed_position && !m.fresh_pose &&
                         (e.camera_T_object.translation() - *m.confirmed_position).norm() >
                             q.lost_drift_rel * m.radius;
    const bool occluded = m.good_level > 0 && e.raw_confidence < q.occluded_drop * m.good_level;
    if (m.low_frames >= q.lost_frames || jumped)
      e.state = TrackState::Lost;
    else if (e.state == TrackState::Lost &&
             (e.quality != Quality::Good || (drifted && m.good_frames < q.lost_frames)))
      e.state = TrackState::Lost;  // leave LOST only on a clearly good match, where it was lost
    else if (drifted && (occluded || e.quality == Quality::Bad))
      e.state = TrackState::Lost;  // wandered off while unsure: probably following clutter
    else if (occluded)
      e.state = TrackState::Occluded;
    else
      e.state = TrackState::Ok;
    if (e.state == TrackState::Ok && e.quality != Quality::Bad)
      m.confirmed_position = e.camera_T_object.translation();
    m.fresh_pose = false;
  }
};

Tracker::Tracker(const Camera& camera, const TrackerConfig& config)
    : impl_(std::make_unique<Impl>(camera, config)) {}

Tracker::Tracker(const Camera& camera) : Tracker(camera, TrackerConfig{}) {}

Tracker::~Tracker() {
  if (!impl_) return;
  // GL objects must be destroyed with their context current.
  gl::ScopedCurrent current(*impl_->context);
  impl_->likelihood.reset();
  impl_->models.clear();
}

int Tracker::addModel(const Mesh& mesh) {
  mesh.validate();
  gl::ScopedCurrent current(*impl_->context);
  auto m = std::make_unique<TrackedModel>(
      mesh, ParticleFilter(impl_->config.filter, mesh.boundingCenter().cast<double>(),
                           std::max(1e-4f, mesh.boundingRadius()),
                           impl_->config.seed + static_cast<unsigned>(impl_->models.size())));
  bool any_textured = false;
  for (bool t : m->mesh.face_textured) any_textured = any_textured || t;
  if (!any_textured) buildCaptureAtlas(m->mesh, impl_->config.edge_source.capture_atlas_size);
  m->motion =
      makeMotionModel(impl_->config.filter.motion_model, impl_->config.filter.velocity_damping);
  m->spin_axis = rotationalSymmetryAxis(m->mesh);
  if (impl_->config.flow.enabled)
    m->flow = std::make_unique<FlowMotion>(  // frames are undistorted before the flow sees them
        m->mesh, Camera(impl_->camera.width(), impl_->camera.height(), impl_->camera.K()),
        impl_->config.flow);
  m->renderer = std::make_unique<gl::MeshRenderer>(*impl_->context, m->mesh);
  m->likelihood_id = impl_->likelihood->addObject(*m->renderer);
  m->estimate.id = static_cast<int>(impl_->models.size());
  impl_->models.push_back(std::move(m));
  return static_cast<int>(impl_->models.size()) - 1;
}

void Tracker::setPose(int id, const Isometry3d& camera_T_object) {
  setPose(id, std::vector<Isometry3d>{camera_T_object});
}

void Tracker::setPose(int id, const std::vector<Isometry3d>& candidates) {
  TrackedModel& m = impl_->model(id);
  if (candidates.empty()) throw Error("object " + std::to_string(id) + ": no candidate pose");
  for (const Isometry3d& c : candidates) {
    if (!isValidTransform(c))
      throw Error("object " + std::to_string(id) + ": pose is not a valid rigid transform (NaN?)");
    if (c.translation().z() <= 0)
      throw Error("object " + std::to_string(id) + ": pose puts the object behind the camera");
  }
  const Isometry3d& camera_T_object = candidates.front();
  m.filter.reset(candidates);
  m.estimate.camera_T_object = camera_T_object;
  m.estimate.confidence = m.estimate.raw_confidence = 0;
  m.estimate.state = TrackState::Ok;
  m.estimate.quality = Quality::Bad;
  m.low_frames = 0;
  m.good_frames = 0;
  m.confirmed_position.reset();  // the new pose is confirmed once it tracks OK, not BAD
  m.search_cooldown = 0;
  m.has_pose = true;
  m.has_previous = false;
  m.fresh_pose = true;
}

std::vector<ObjectEstimate> Tracker::track(const cv::Mat& frame) {
  Impl& d = *impl_;
  if (frame.empty()) throw Error("empty frame");
  const auto t_start = Clock::now();
  cv::Mat bgr;
  if (frame.channels() == 1)
    cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
  else if (frame.channels() == 3 && frame.depth() == CV_8U)
    bgr = frame;
  else if (frame.channels() == 4 && frame.depth() == CV_8U)
    cv::cvtColor(frame, bgr, cv::COLOR_BGRA2BGR);
  else
    throw Error("frame must be 8-bit grey, BGR or BGRA");
  d.undistorter.apply(bgr, d.last_frame);
  if (d.last_frame.data == frame.data) d.last_frame = d.last_frame.clone();
  d.times = {};
  d.times.undistort = msSince(t_start);

  if (d.config.schedule.frame_budget_ms > 0) d.scheduleParticles();
  gl::ScopedCurrent current(*d.context);
  auto t = Clock::now();
  const cv::Mat grey = toGreyFloat(d.last_frame);
  d.likelihood->setFrame(grey, d.cameraRoi());
  d.times.camera_edges = msSince(t);
  if (d.config.flow.enabled) {
    t = Clock::now();
    std::swap(d.flow_previous, d.flow_current);
    d.flow_current = makeFlowFrame(d.last_frame, d.config.flow);
    d.times.camera_edges += msSince(t);
  }

  std::vector<ObjectEstimate> out;
  for (auto& mp : d.models) {
    TrackedModel& m = *mp;
    if (!m.has_pose) {
      out.push_back(m.estimate);
      continue;
    }
    t = Clock::now();
    // The representative pose: the weighted mean of the previous step, moved by the motion model
    // (or by the optical flow's measurement).
    const Isometry3d prediction = d.choosePrediction(m, d.shadingFor(m));
    d.times.model_edges += msSince(t);
    t = Clock::now();
    const int id = m.likelihood_id;
    Likelihood& likelihood = *d.likelihood;
    FilterStep step = m.filter.step(
        [&](const std::vector<Isometry3d>& poses, std::vector<EdgeScore>& scores,
            double coarseness) {
          const auto t_eval = Clock::now();
          likelihood.setCoarseness(coarseness);
          likelihood.evaluate(id, poses, scores);
          d.times.evaluate += msSince(t_eval);
        },
        prediction,
        m.fresh_pose || m.search_cooldown > 0 ? 0.0 : d.config.filter.search_drop * m.good_level,
        [&](Isometry3d& camera_T_object) {
          if (d.config.alignment.iterations <= 0) return false;
          return likelihood.align(id, camera_T_object, m.mesh.boundingCenter().cast<double>(),
                                  d.config.alignment) > 0;
        });
    if (m.spin_axis && d.config.filter.spin_search_deg > 0) d.searchSpin(m, step);
    if (m.search_cooldown > 0) --m.search_cooldown;
    if (step.searched && step.mean_confidence < d.config.filter.search_drop * m.good_level)
      m.search_cooldown =
          d.config.filter.search_cooldown_frames;  // still low: do not search every frame
    const double step_ms = msSince(t);
    d.times.particles += step_ms;
    const ParticleFilterConfig& used = m.filter.config();
    const double cost = step_ms / evaluationsPerStep(used, used.particles, m.spin_axis.has_value());
    m.ms_per_evaluation = m.ms_per_evaluation > 0 ? 0.8 * m.ms_per_evaluation + 0.2 * cost : cost;
    m.estimate.particles = used.particles;
    d.updateState(m, step);
    out.push_back(m.estimate);
  }
  d.times.total = msSince(t_start);
  const double fixed = d.times.total - d.times.particles;
  d.fixed_ms = d.frame_index > 0 ? 0.8 * d.fixed_ms + 0.2 * fixed : fixed;
  ++d.frame_index;
  return out;
}

void Tracker::setMotionModel(int id, std::shared_ptr<MotionModel> motion_model) {
  if (!motion_model)
    throw Error("object " + std::to_string(id) + ": motion model must not be null");
  impl_->model(id).motion = std::move(motion_model);
  impl_->model(id).external_motion = true;
}

int Tracker::captureTexture(int id) {
  Impl& d = *impl_;
  TrackedModel& m = d.model(id);
  if (d.last_frame.empty()) throw Error("captureTexture: no frame tracked yet");
  if (!m.has_pose) throw Error("captureTexture: object " + std::to_string(id) + " has no pose");
  gl::ScopedCurrent current(*d.context);
  const cv::Rect roi =
      gl::MeshRenderer::projectedBounds(m.mesh, d.camera, m.estimate.camera_T_object, 2);
  if (roi.area() == 0) return 0;
  gl::ShadingOptions flat;
  flat.use_texture.assign(m.mesh.faceCount(), false);
  const gl::RenderedView view = m.renderer->render(d.camera, m.estimate.camera_T_object, flat, roi);
  cv::Mat face_id(d.last_frame.size(), CV_32S, cv::Scalar(-1));
  view.face_id.copyTo(face_id(roi));
  // Copy on write: cv::Mat copies share pixels, so capturing in place would repaint the mesh
  // the caller passed to addModel (and any copy taken of model(id)) behind their backs.
  m.mesh.texture = m.mesh.texture.clone();
  const int updated = blort::captureTexture(
      m.mesh, m.capture, d.last_frame, face_id, d.camera, m.estimate.camera_T_object,
      d.config.edge_source.capture_max_angle_deg * M_PI / 180.0);
  if (updated > 0) m.renderer->setTexture(m.mesh.texture);
  return updated;
}

bool Tracker::wantsTextureCapture(int id) const {
  const TrackedModel& m = impl_->model(id);
  return m.has_pose &&
         hasUncapturedVisibleFace(m.mesh, m.capture, impl_->camera, m.estimate.camera_T_object,
                                  impl_->config.edge_source.capture_max_angle_deg * M_PI / 180.0);
}

const Mesh& Tracker::model(int id) const { return impl_->model(id).mesh; }

void Tracker::saveModel(int id, const std::string& obj_path) const {
  saveMeshObj(impl_->model(id).mesh, obj_path);
}

ObjectEstimate Tracker::estimate(int id) const { return impl_->model(id).estimate; }

size_t Tracker::objectCount() const { return impl_->models.size(); }

cv::Mat Tracker::drawOverlay(const cv::Mat& frame) const {
  Impl& d = *impl_;
  cv::Mat canvas;
  if (frame.channels() == 1)
    cv::cvtColor(frame, canvas, cv::COLOR_GRAY2BGR);
  else
    canvas = frame.clone();
  gl::ScopedCurrent current(*d.context);
  for (const auto& mp : d.models) {
    const TrackedModel& m = *mp;
    if (!m.has_pose) continue;
    const cv::Rect roi =
        gl::MeshRenderer::projectedBounds(m.mesh, d.camera, m.estimate.camera_T_object, 2);
    if (roi.area() == 0) continue;
    gl::ShadingOptions flat;
    flat.use_texture.assign(m.mesh.faceCount(), false);
    const gl::RenderedView view =
        m.renderer->render(d.camera, m.estimate.camera_T_object, flat, roi);
    const cv::Scalar colour = m.estimate.state == TrackState::Ok         ? cv::Scalar(0, 255, 0)
                              : m.estimate.state == TrackState::Occluded ? cv::Scalar(0, 220, 255)
                                                                         : cv::Scalar(0, 0, 255);
    // Outline where the rendered face id changes: silhouette and the edges between faces whose
    // normals differ (smooth parts of one surface are skipped).
    const cv::Mat& ids = view.face_id;
    for (int y = 0; y + 1 < ids.rows; ++y)
      for (int x = 0; x + 1 < ids.cols; ++x) {
        const int a = ids.at<int>(y, x), b = ids.at<int>(y, x + 1), c = ids.at<int>(y + 1, x);
        if (a != b || a != c) {
          const cv::Point p(x + roi.x, y + roi.y);
          if (p.x < canvas.cols && p.y < canvas.rows)
            canvas.at<cv::Vec3b>(p) = cv::Vec3b(colour[0], colour[1], colour[2]);
        }
      }
    char label[96];
    std::snprintf(label, sizeof(label), "#%d c=%.2f %s %s", m.estimate.id, m.estimate.confidence,
                  toString(m.estimate.quality), toString(m.estimate.state));
    cv::putText(canvas, label, cv::Point(roi.x, std::max(12, roi.y - 4)), cv::FONT_HERSHEY_SIMPLEX,
                0.45, colour, 1, cv::LINE_AA);
  }
  return canvas;
}

std::string Tracker::rendererName() const {
  return impl_->context->renderer() + " [" + gl::backendName(impl_->context->backend()) +
         ", likelihood " + impl_->likelihood->name() + "]";
}

const StageTimes& Tracker::lastStageTimes() const { return impl_->times; }
const Camera& Tracker::camera() const { return impl_->camera; }
const TrackerConfig& Tracker::config() const { return impl_->config; }

}  // namespace blort
