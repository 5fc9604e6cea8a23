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
///
/// Geometry edges (silhouette and creases) are not taken from the representative render's
/// edge image but from the mesh's edges: those that can show near the representative pose are
/// sampled along their parts the representative depth buffer does not hide (self-occlusion of
/// non-convex models), and each particle decides visibility per edge from the front/back facing
/// of its two adjacent faces. A particle turned to show more of a side then also shows more of
/// its outline, which is what the paper's m/n_max term rewards; edges lifted from a
/// representative view could not grow that way. Texture edges come from face interiors only.
class CpuLikelihood : public Likelihood {
 public:
  /// geometry_edge_weight: weight of one explicit geometry-edge sample relative to one texture
  /// edge sample (0 disables explicit geometry edges; see setRepresentative).
  CpuLikelihood(const Camera& camera, const EdgeParams& camera_edges, const EdgeParams& model_edges,
                int max_model_points, float geometry_edge_weight = 1.0f);
  ~CpuLikelihood() override;

  std::string name() const override { return "cpu"; }
  int addObject(const gl::MeshRenderer& renderer) override;
  void setFrame(const cv::Mat& grey, cv::Rect roi) override;
  /// setFrame for a backend used only to align (AlignedGlLikelihood): the thin camera edges
  /// align() needs, without the spreading that evaluate() reads.
  void setFrameForAlignment(const cv::Mat& grey, cv::Rect roi);
  void setRepresentative(int object, const Isometry3d& camera_T_object,
                         const gl::ShadingOptions& shading) override;
  void setCoarseness(double coarseness) override;
  void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                std::vector<EdgeScore>& scores) override;

  /// Like evaluate, with each texture-edge sample's orientation projected in the pose's own view
  /// from its surface tangent (see Likelihood::evaluateViewCorrected).
  bool evaluateViewCorrected(int object, const std::vector<Isometry3d>& camera_T_object,
                             std::vector<EdgeScore>& scores) override;
  /// Gauss-Newton alignment of the object's edge samples (texture and geometry) to the
  /// camera's thin edges: see tracker/likelihood.h. Returns the matched samples of the last
  /// iteration (0: nothing to align, pose unchanged).
  int align(int object, Isometry3d& camera_T_object, const Eigen::Vector3d& object_centre,
            const AlignmentParams& params) override;

  /// What evaluate() reads for one object, packed for an evaluator on another processor
  /// (GlSampleLikelihood) in std430 layout: per texture-edge sample (x, y, z, orientation
  /// code); per geometry candidate kCandidateVec4s vec4s: (a, t0), (b, t1), (left normal, its
  /// offset), (right normal, its offset), (midpoint, samples per px), (left width, right width,
  /// sharp, 0). Valid until the next setRepresentative of that object.
  struct PackedObject {
    std::vector<Eigen::Vector4f> samples;
    std::vector<Eigen::Vector4f> candidates;
  };
  static constexpr int kCandidateVec4s = 6;
  void packObject(int object, PackedObject& out) const;
  /// Strength of each camera-edge distance code at the current coarseness (256 entries).
  const float* strengthOfDistance() const { return strength_of_distance_; }
  float geometryEdgeWeight() const { return geometry_edge_weight_; }
  const Camera& camera() const { return camera_; }
  /// Projected width (px) from which a sharp edge counts fully (see edgeVisibility).
  static constexpr float fullWidthPx() { return kFullWidthPx; }

  /// Number of edge-texture samples of the object for the current frame (for diagnostics).
  size_t modelEdgeCount(int object) const;
  /// Camera edge image of the current frame (spread), for diagnostics and overlays.
  const EdgeImage& cameraEdges() const;

 private:
  template <bool kViewCorrected>
  void evaluateSamples(int object, const std::vector<Isometry3d>& camera_T_object,
                       std::vector<EdgeScore>& scores);
  struct Object;
  struct GeometryCandidate;
  /// Geometry edges that can show near the representative pose, sampled along their parts not
  /// hidden by the model itself (depth test against the representative render), at most
  /// max_model_points samples.
  void buildGeometrySamples(Object& obj, const Isometry3d& camera_T_object,
                            const gl::RenderedView& view) const;
  /// Weight of candidate edge c seen from `eye` (object frame): 0 when hidden, growing with
  /// the projected width of a sharp edge's front-facing faces, 1 on a smooth surface's contour.
  float edgeVisibility(const Object& obj, const GeometryCandidate& c,
                       const Eigen::Vector3f& eye) const;
  /// Projected width (px) of a sharp edge's widest front-facing face from which it counts fully:
  /// beyond the camera edges' fine spreading, so the edge no longer shares camera edge pixels
  /// with the face's other border.
  static constexpr float kFullWidthPx = 12.0f;
  /// Fewest samples a geometry edge gets when the outline is thinned (see thinGeometryCandidates).
  static constexpr float kMinEdgeSamples = 4.0f;
  static void thinGeometryCandidates(std::vector<GeometryCandidate>& candidates, int max_points);
  EdgeScore scoreGeometryEdges(const Object& obj, const Isometry3d& camera_T_object,
                               const float (&P)[3][4]) const;
  Camera camera_;
  EdgeParams camera_params_, model_params_;
  int max_model_points_;
  float geometry_edge_weight_;
  EdgeImage camera_thin_;            // thin camera edges of the frame (alignment)
  EdgeImage camera_edges_;           // spread camera edges of the frame (likelihood)
  float strength_of_distance_[256];  // camera edge strength per distance code (coarseness LUT)
  std::vector<std::unique_ptr<Object>> objects_;
  struct AlignScratch;
  std::unique_ptr<AlignScratch> align_scratch_;  // align()'s buffers, reused every frame
};

}  // namespace blort
