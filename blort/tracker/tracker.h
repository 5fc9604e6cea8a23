#pragma once
// The public tracking API: objects, poses, frames in; camera_T_object, confidence, state out.
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/tracker/config.h"
#include "blort/tracker/motion_model.h"

namespace blort {

/// Edge-match quality of the current estimate (thresholds in QualityConfig).
enum class Quality { Good, Fair, Bad };
/// Tracking state from confidence and motion (QualityConfig documents the rules).
enum class TrackState { Ok, Occluded, Lost };
const char* toString(Quality quality);
const char* toString(TrackState state);

/// Per-object result of one tracked frame.
struct ObjectEstimate {
  int id = -1;
  Isometry3d camera_T_object = Isometry3d::Identity();
  double confidence = 0;      ///< smoothed edge confidence c at the mean pose, [0,1]
  double raw_confidence = 0;  ///< this frame's unsmoothed confidence
  Quality quality = Quality::Bad;
  TrackState state = TrackState::Lost;
  int particles = 0;  ///< particles per iteration used for this frame
};

/// Time spent in each stage of the last track() call (milliseconds), summed over objects.
struct StageTimes {
  double undistort = 0;  ///< frame conversion + undistortion ("frame upload" on the CPU path)
  double camera_edges =
      0;  ///< camera image processing: grey, Gaussian, gradient, thinning, spreading
  double model_edges = 0;  ///< edge-texture re-projection at the representative pose
  double particles = 0;    ///< the whole particle filter step (includes `evaluate`)
  double evaluate = 0;     ///< likelihood evaluation of all hypotheses (particle rendering or
                           ///< projection, reduction, readback); particles - evaluate is the
                           ///< filter's own work (resampling, perturbation, mean, refinement)
  double total = 0;
};

namespace gl {
class Context;
}
struct GlLikelihoodOptions;

/// Where a tracker evaluates its particles' likelihood (TrackerConfig::backend).
enum class LikelihoodBackend {
  Cpu,        ///< CpuLikelihood: the default on software rasterisers such as llvmpipe
  GlAtlas,    ///< GlLikelihood: instanced draw into a tile atlas (the reference GL path)
  GlSamples,  ///< GlSampleLikelihood: the CPU likelihood's evaluation in a compute shader
};
/// The backend a tracker with `config` on `context` uses: cpu, gl and gl-samples as named;
/// auto is cpu on a software renderer and gl-samples on a hardware one (the tracker falls
/// back to the atlas when the context has no compute shaders).
LikelihoodBackend chooseLikelihoodBackend(const TrackerConfig& config, const gl::Context& context);
/// The GL likelihood's options for `config` on `context` (gl_max_tile_px resolved).
GlLikelihoodOptions glLikelihoodOptions(const TrackerConfig& config, const gl::Context& context);

/// Monocular edge-based 6-DoF tracker of known objects (BLORT §IV): owns an off-screen GL
/// context, one particle filter per object and the chosen likelihood backend.
class Tracker {
 public:
  /// Throws blort::Error for an invalid config or when no GL context can be created.
  Tracker(const Camera& camera, const TrackerConfig& config);
  /// With the default configuration (out of line: a default-argument temporary of the config
  /// made GCC 12 at -O2 warn, falsely, about its strings in every caller).
  explicit Tracker(const Camera& camera);
  ~Tracker();
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;

  /// Adds an object; returns its id. A mesh without any texture gets a capture atlas so that
  /// captureTexture() can give it one.
  int addModel(const Mesh& mesh);
  /// Sets (resets) an object's pose: all particles collapse onto it. Throws on NaN/invalid pose.
  void setPose(int id, const Isometry3d& camera_T_object);
  /// Sets an object's pose to the first of several candidates and lets the next track() choose
  /// among them by the likelihood (the particles start spread over all of them): for
  /// re-initialisation from near-tied recognition hypotheses. Throws on an empty list or a
  /// NaN/invalid pose.
  void setPose(int id, const std::vector<Isometry3d>& candidates);

  /// Replaces an object's motion model (default: the config's filter_motion_model). External
  /// predictors (push prediction, physics) plug in here; the tracker keeps a reference.
  void setMotionModel(int id, std::shared_ptr<MotionModel> motion_model);

  /// Tracks all objects in one frame (BGR or grey, camera size; distorted frames are
  /// undistorted here). Throws blort::Error on empty frames or wrong size.
  std::vector<ObjectEstimate> track(const cv::Mat& frame);

  /// Captures colour texture onto the object's visible faces from the last frame at its
  /// current pose; returns the number of faces updated. The texture is copied on write: the
  /// mesh given to addModel() and copies taken of model() never change.
  int captureTexture(int id);
  /// True when the object shows a face that has never been captured (for auto capture).
  bool wantsTextureCapture(int id) const;

  /// The object's mesh with its current (captured) texture.
  const Mesh& model(int id) const;
  /// Saves the object's mesh with its current (captured) texture as OBJ+MTL+PNG.
  void saveModel(int id, const std::string& obj_path) const;
  ObjectEstimate estimate(int id) const;
  size_t objectCount() const;

  /// Draws each object's projected model edges and state onto a copy of the undistorted frame.
  cv::Mat drawOverlay(const cv::Mat& frame) const;

  std::string rendererName() const;  ///< GL renderer + likelihood backend
  const StageTimes& lastStageTimes() const;
  const Camera& camera() const;
  const TrackerConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace blort
