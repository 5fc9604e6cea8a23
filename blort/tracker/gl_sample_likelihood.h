#pragma once
// GPU evaluation of the CPU backend's sample likelihood: one compute dispatch per iteration.
#include <memory>
#include <vector>

#include "blort/gl/context.h"
#include "blort/gl/program.h"
#include "blort/tracker/cpu_likelihood.h"

namespace blort {

/// The likelihood of CpuLikelihood (surface-attached edge-texture samples, per-particle
/// geometry-edge visibility) with its per-particle evaluation in a GL compute shader
/// (shaders/gls_evaluate.comp.glsl): all particles of an iteration in one dispatch, one
/// workgroup per particle, two floats per particle read back. Frame processing, the
/// representative view, the view-corrected scores and the edge alignment stay with the wrapped
/// CpuLikelihood, so both give the same scores up to float summation order.
///
/// Why beside the tile-atlas GL path (GlLikelihood): that path rasterises the re-projected
/// edge texture into every particle's tile, and the backward lookup of a one-pixel-wide edge
/// texture at another pose loses edge texels, which pulls the estimate towards the
/// representative pose (docs/tracker-measurements.md, "The GL path"); forward-projecting the
/// samples has no such resampling. Needs OpenGL 4.3 (compute shaders, shader storage buffers). The
/// context must be current on the calling thread for every call after construction.
class GlSampleLikelihood : public Likelihood {
 public:
  /// Where the camera edges' strengths are looked up once per frame and coarseness (the
  /// evaluation reads them as 16-bit pairs): a compute pass (gls_strength.comp.glsl) on a GPU,
  /// the CPU on a software renderer, where the pass costs about 3x the loop plus its upload
  /// (llvmpipe, a 68k-pixel ROI: 0.33 against ~0.1 ms, twice or more per frame). Auto picks by
  /// gl::Context::isSoftware; the tests run both.
  enum class StrengthPairsOn { Auto, Gpu, Cpu };
  /// `cpu` must not be null; it is built for the same camera. Throws blort::Error when the
  /// context has no compute shaders.
  GlSampleLikelihood(gl::Context& context, std::unique_ptr<CpuLikelihood> cpu,
                     StrengthPairsOn pairs_on = StrengthPairsOn::Auto);
  ~GlSampleLikelihood() override;

  std::string name() const override { return "gl-samples"; }
  int addObject(const gl::MeshRenderer& renderer) override;
  void setFrame(const cv::Mat& grey, cv::Rect roi) override;
  void setRepresentative(int object, const Isometry3d& camera_T_object,
                         const gl::ShadingOptions& shading) override;
  void setCoarseness(double coarseness) override;
  void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                std::vector<EdgeScore>& scores) override;
  bool evaluateViewCorrected(int object, const std::vector<Isometry3d>& camera_T_object,
                             std::vector<EdgeScore>& scores) override {
    return cpu_->evaluateViewCorrected(object, camera_T_object, scores);
  }
  int align(int object, Isometry3d& camera_T_object, const Eigen::Vector3d& object_centre,
            const AlignmentParams& params) override {
    return cpu_->align(object, camera_T_object, object_centre, params);
  }

 private:
  /// A shader storage buffer that grows (never shrinks) to the largest upload
  /// (gl::uploadStorageBuffer).
  struct GrowingBuffer {
    gl::Buffer buffer;
    size_t capacity = 0;
  };
  struct ObjectBuffers {
    GrowingBuffer samples, candidates, work_items;
    int sample_count = 0, work_item_count = 0;
  };
  void upload(GrowingBuffer& target, const void* data, size_t bytes);
  void uploadStrengths();
  /// Runs gls_strength.comp.glsl: the camera edges' strengths at the current coarseness.
  void computeStrengthPairs();

  gl::Context& context_;
  const gl::Api& gl_;
  std::unique_ptr<CpuLikelihood> cpu_;
  const bool pairs_on_cpu_;
  gl::Program program_, strength_program_;
  std::vector<ObjectBuffers> objects_;
  // Per frame: the camera edges' distance codes (bytes, for the strength pass) and taps
  // (strength pairs, filled in per coarseness, and orientation quads); the shaders' comments
  // give the layouts.
  GrowingBuffer distance_, camera_taps_, strengths_, poses_, scores_;
  int camera_pixels_ = 0;  // of the camera-edge ROI
  bool has_camera_edges_ = false;
  bool strengths_dirty_ = true;  // strengths_ not uploaded for the current coarseness
  bool pairs_stale_ = true;      // strength pairs not computed for this frame and coarseness
  double coarseness_ = -1;       // of the last setCoarseness; none yet
  // Scratch reused every call (no per-frame allocation once warmed up).
  CpuLikelihood::PackedObject packed_;
  std::vector<uint8_t> distance_bytes_;
  std::vector<uint32_t> taps_;
  std::vector<Eigen::Vector4f> pose_rows_;
  std::vector<Eigen::Vector2i> work_items_;
  std::vector<float> score_data_;
};

}  // namespace blort
