#pragma once
// GPU backend of the edge likelihood (paper §4): camera and model edges are extracted in
// shaders, the representative view's edges are re-projected onto the surface as a temporary
// edge texture, and all particles of one evaluate() are rendered in one instanced draw into a
// tile atlas that is reduced to (m, n) per particle.
#include <memory>

#include "blort/gl/context.h"
#include "blort/imgproc/edges.h"
#include "blort/tracker/likelihood.h"

namespace blort {

/// How the per-tile sums of the particle atlas are formed.
enum class AtlasReduction {
  Auto,      ///< Readback on software rasterisers (Context::isSoftware()), Compute otherwise
  Compute,   ///< float atlas, one compute workgroup per tile, O(particles) floats read back
  Readback,  ///< 8-bit atlas (m, n quantised to 0..255) read back and summed on the CPU
};

/// Tuning of GlLikelihood; the defaults suit both GPUs and llvmpipe.
struct GlLikelihoodOptions {
  AtlasReduction reduction = AtlasReduction::Auto;
  /// Largest tile side (pixels) at full resolution; objects whose projection is larger are
  /// evaluated in a camera scaled down (by a multiple of 1/32) so tiles stay about this small.
  int max_tile_px = 128;
  /// Fixed working-camera scale in (0, 1] (e.g. 0.5 for half-resolution tiles); 0 chooses it
  /// per representative view from max_tile_px.
  double scale = 0;
  /// Largest atlas side (pixels); more particles than fit are drawn in several batches.
  int max_atlas_px = 4096;
};

/// Visibility tolerance of the edge texture (shadow-map test against the representative
/// depth): a surface point at representative depth z_p keeps the edge of its texel with depth
/// z_t when |z_p - z_t| <= kAbsoluteM + kRelative * z_t. Large enough for half a texel on a
/// grazing face, far below the thickness of an object (hidden surfaces).
struct EdgeVisibilityBias {
  static constexpr float kAbsoluteM = 0.003f;
  static constexpr float kRelative = 0.01f;
};

/// Render-and-compare likelihood on the GPU (or llvmpipe) through the context's GL 4.3+ API.
/// The context must be current on the calling thread for every call; the constructor and the
/// destructor bind it themselves when it is current nowhere. Non-finite particle poses score
/// {0, 0} (zero weight) rather than throwing, so one bad particle cannot abort a frame; a
/// non-finite representative pose throws blort::Error. Particles out of view or behind the
/// camera score {0, 0}; geometry nearer than 1/20 of the farthest particle's depth is clipped.
/// Semantics (defined by tests/support/reference_likelihood.h): per pixel of a particle's view
/// n += 1 where the visible surface carries a re-projected edge, m += s_c * Phi there.
class GlLikelihood : public Likelihood {
 public:
  GlLikelihood(gl::Context& context, const Camera& camera, const EdgeParams& camera_edges,
               const EdgeParams& model_edges, const GlLikelihoodOptions& options = {});
  ~GlLikelihood() override;
  GlLikelihood(const GlLikelihood&) = delete;
  GlLikelihood& operator=(const GlLikelihood&) = delete;

  std::string name() const override { return "gl"; }
  int addObject(const gl::MeshRenderer& renderer) override;
  void setFrame(const cv::Mat& grey, cv::Rect roi) override;
  void setRepresentative(int object, const Isometry3d& camera_T_object,
                         const gl::ShadingOptions& shading) override;
  /// Coarse-to-fine camera edge spreading as in CpuLikelihood (no re-spreading needed: the
  /// camera edge texture keeps distances, the particle pass applies the decay).
  void setCoarseness(double coarseness) override;
  void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                std::vector<EdgeScore>& scores) override;
  /// Like evaluate, with each edge texel's orientation turned into the particle's view by the
  /// local map between the two views (screen-space derivatives of the representative-view
  /// position; within a face that map is a homography).
  bool evaluateViewCorrected(int object, const std::vector<Isometry3d>& camera_T_object,
                             std::vector<EdgeScore>& scores) override;

  /// The reduction in use (never Auto) and a way to switch it (e.g. to compare both).
  AtlasReduction reduction() const;
  void setReduction(AtlasReduction reduction);

  /// Working-camera scale of the object's current representative view (1 = full resolution).
  double workingScale(int object) const;
  /// Diagnostics (slow: reads textures back). Spread camera edges of the current frame in the
  /// CPU chain's 8-bit encoding (strength of the finest spreading).
  EdgeImage cameraEdges() const;
  /// The object's edge texture over its representative ROI (working pixels): CV_32FC4 texels
  /// (orientation or -1, representative depth, dx, dy), see gll_attach.frag.glsl.
  cv::Mat modelEdgeTexture(int object, cv::Rect* roi = nullptr) const;

 private:
  struct Object;
  struct Impl;
  gl::Context& context_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace blort
