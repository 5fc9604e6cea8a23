#pragma once
// Plain C++ definition of the likelihood that GlLikelihood computes, for tests: the camera edge
// image from the CPU chain, the representative view rendered by MeshRenderer with CPU thin
// edges, and each particle's view ray-cast pixel by pixel against the mesh.
#include <memory>

#include "blort/imgproc/edges.h"
#include "blort/tracker/likelihood.h"

namespace blort::test {

/// Reference semantics of the re-projected edge texture (paper §4.1) and of m, n (§4.2):
///  * Model edges: thin edges (thinEdges) of the representative render over its ROI
///    (projectedBounds with a 4 px margin, in the working camera). An edge pixel on the
///    background (depth 0) is attached to the surface neighbour across the edge -- of its two
///    NMS neighbours the one with depth, the nearer if both -- remembering the offset back; a
///    surface pixel's own edge wins, else the first attaching neighbour in raster order. The
///    ROI's outer ring of pixels carries no edge.
///  * For every pixel of a particle's view (working camera, inside its projected bounds) the
///    nearest front-facing mesh hit X is mapped into the representative view; if the rounded
///    texel carries an edge and X is visible there (|z - z_texel| <= abs + rel * z_texel),
///    n += 1 and m += s_c * Phi(o_model, o_camera), the camera edge taken at the pixel plus the
///    offset, mapped to full resolution (floor((w + 0.5) / scale)), nothing outside the camera
///    ROI or the image; s_c = decay^distance from
///    EdgeImage::distance, zero beyond levels + 0.5 px (levels, decay per setCoarseness, as in
///    CpuLikelihood).
/// Non-finite particle poses score {0, 0}.
class ReferenceLikelihood : public Likelihood {
 public:
  struct Bias {
    float absolute_m = 0.003f;
    float relative = 0.01f;
  };
  ReferenceLikelihood(const Camera& camera, const EdgeParams& camera_edges,
                      const EdgeParams& model_edges, Bias bias);
  ~ReferenceLikelihood() override;

  std::string name() const override { return "reference"; }
  int addObject(const gl::MeshRenderer& renderer) override;
  void setFrame(const cv::Mat& grey, cv::Rect roi) override;
  /// Renders through the object's MeshRenderer: its context must be current.
  void setRepresentative(int object, const Isometry3d& camera_T_object,
                         const gl::ShadingOptions& shading) override;
  void setCoarseness(double coarseness) override;
  void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                std::vector<EdgeScore>& scores) override;

  /// Working-camera scale used by later setRepresentative calls (match
  /// GlLikelihood::workingScale); 1 = full resolution.
  void setScale(double scale) { scale_ = scale; }
  /// Number of texels of the object's attached edge texture.
  int modelEdgeCount(int object) const;
  const EdgeImage& cameraEdges() const { return camera_edges_; }

 private:
  struct Object;
  EdgeScore score(const Object& obj, const Isometry3d& camera_T_object) const;
  Camera camera_;
  EdgeParams camera_params_, model_params_;
  Bias bias_;
  double scale_ = 1.0;
  EdgeImage camera_edges_;
  float strength_of_distance_[256];  // camera edge strength per EdgeImage::distance code
  std::vector<std::unique_ptr<Object>> objects_;
};

}  // namespace blort::test
