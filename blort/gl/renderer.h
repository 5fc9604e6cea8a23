#pragma once
// Renders a Mesh at camera_T_object into an off-screen framebuffer and reads back colour,
// metric depth and face ids of a region: used for the representative view, texture capture,
// overlays and the synthetic sequence generator.
#include <opencv2/core.hpp>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/gl/context.h"

namespace blort::gl {

/// What a render produced over the requested region of interest (ROI, in image pixels).
struct RenderedView {
  cv::Rect roi;     ///< region of the camera image these images cover
  cv::Mat colour;   ///< CV_8UC3 BGR; background black
  cv::Mat depth;    ///< CV_32F camera-frame z in metres; 0 where background
  cv::Mat face_id;  ///< CV_32S polygon id; -1 where background
};

/// How faces are shaded in a render.
struct ShadingOptions {
  /// Per face: true -> sample the mesh texture; false -> flat Lambert shading of a per-face
  /// grey albedo (makes geometry edges between faces visible to an edge detector). Empty means
  /// "textured faces use texture".
  std::vector<bool> use_texture;
  /// Direction towards the light in the camera frame (used for flat shading and, when
  /// light_textured is true, to modulate textured faces).
  Eigen::Vector3f light_direction{0.3f, -0.5f, -1.0f};
  float ambient = 0.35f;        ///< ambient term of the Lambert model, [0,1]
  bool light_textured = false;  ///< modulate texture by Lambert shading (generator realism)
};

/// GPU-resident copy of one mesh (vertex buffers + texture) bound to a Context.
class MeshRenderer {
 public:
  /// Uploads the mesh; the context must be current on the calling thread.
  MeshRenderer(Context& context, const Mesh& mesh);
  ~MeshRenderer();
  MeshRenderer(const MeshRenderer&) = delete;
  MeshRenderer& operator=(const MeshRenderer&) = delete;

  /// Replaces the colour texture (e.g. after texture capture). CV_8UC3 BGR.
  void setTexture(const cv::Mat& texture_bgr);

  /// Renders the mesh with the camera's undistorted pinhole model; roi must lie inside the
  /// image (empty roi = whole image). Near/far planes are derived from the mesh bounds and pose.
  /// Throws blort::Error on a non-finite pose.
  RenderedView render(const Camera& camera, const Isometry3d& camera_T_object,
                      const ShadingOptions& shading = {}, cv::Rect roi = cv::Rect()) const;

  /// Screen-space bounding box of the projected mesh bounds, clipped to the image (may be empty).
  static cv::Rect projectedBounds(const Mesh& mesh, const Camera& camera,
                                  const Isometry3d& camera_T_object, int margin_px = 0);

  const Mesh& mesh() const { return mesh_; }
  Context& context() const { return context_; }

 private:
  struct Impl;
  Context& context_;
  Mesh mesh_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace blort::gl
