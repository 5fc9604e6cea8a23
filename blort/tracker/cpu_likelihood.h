#pragma once
// CPU backend of the edge likelihood: the edge texture of the representative view is stored as
// surface-attached samples (one per edge texel) and forward-projected for each particle.
#include <memory>

#include "blort/imgproc/edges.h"
#include "blort/tracker/likelihood.h"

namespace blort {

/// Vectorisable CPU evaluation for software renderers (llvmpipe): the representative view is
/// rendered once per frame through GL, its edges are lifted to object-frame points with the
/// depth buffer, and each particle projects those points instead of rasterising the mesh. On the
/// set of edge texels this is the same function the GL path computes by rasterising the edge
/// texture; it differs only in resampling when a particle's scale differs from the
/// representative view's.
class CpuLikelihood : public Likelihood {
 public:
  CpuLikelihood(const Camera& camera, const EdgeParams& camera_edges,
                const EdgeParams& model_edges, int max_model_points);
  ~CpuLikelihood() override;

  std::string name() const override { return "cpu"; }
  int addObject(const gl::MeshRenderer& renderer) override;
  void setFrame(const cv::Mat& grey, cv::Rect roi) override;
  void setRepresentative(int object, const Isometry3d& camera_T_object,
                         const gl::ShadingOptions& shading) override;
  void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                std::vector<EdgeScore>& scores) override;

  /// Number of edge-texture samples of the object for the current frame (for diagnostics).
  size_t modelEdgeCount(int object) const;
  /// Camera edge image of the current frame (spread), for diagnostics and overlays.
  const EdgeImage& cameraEdges() const;

 private:
  struct Object;
  Camera camera_;
  EdgeParams camera_params_, model_params_;
  int max_model_points_;
  EdgeImage camera_edges_;
  std::vector<std::unique_ptr<Object>> objects_;
};

}  // namespace blort
