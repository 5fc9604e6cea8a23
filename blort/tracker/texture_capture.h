#pragma once
// Online texture capture (BLORT learning workflow): copies camera colour onto visible faces.
#include <opencv2/core.hpp>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"

namespace blort {

/// Per face: cosine between its area-weighted normal and the direction to the camera (at its
/// centroid); -1 for degenerate faces. Positive means front-facing.
std::vector<double> faceViewCosines(const Mesh& mesh, const Isometry3d& camera_T_object);

/// Gives every face its own chart in a fresh square atlas (planar projection of the polygon
/// onto its plane), so captured colour has somewhere to go. Existing UVs and texture are
/// replaced; the atlas starts black and every face untextured.
void buildCaptureAtlas(Mesh& mesh, int atlas_size);

/// Per-face record of how frontally each face's texture was seen (cosine of view angle, 0 =
/// never captured). Keeping the most frontal view per face avoids smearing across views.
struct CaptureState {
  std::vector<double> best_cosine;
};

/// Captures colour from `frame` (undistorted, BGR) at camera_T_object onto faces seen within
/// max_angle whose view is more frontal than any earlier capture. `face_id` is the renderer's
/// face id image over the full frame (-1 background) for the visibility test. Returns the
/// number of faces updated; marks them textured.
int captureTexture(Mesh& mesh, CaptureState& state, const cv::Mat& frame, const cv::Mat& face_id,
                   const Camera& camera, const Isometry3d& camera_T_object, double max_angle_rad);

/// True when some face visible within max_angle has never been captured (for `auto` capture).
bool hasUncapturedVisibleFace(const Mesh& mesh, const CaptureState& state, const Camera& camera,
                              const Isometry3d& camera_T_object, double max_angle_rad);

}  // namespace blort
