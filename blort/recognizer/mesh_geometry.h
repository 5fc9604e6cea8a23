#pragma once
// CPU geometry on meshes used by learning and recognition: projected silhouettes (rays:
// intersectRay in blort/core/mesh.h).
#include <opencv2/core.hpp>
#include <optional>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"

namespace blort {

/// CV_8U mask (camera size, 255 inside) of the mesh's projected silhouette at camera_T_object:
/// the union of its projected front-facing triangles (any part behind the camera is skipped).
cv::Mat projectSilhouette(const Mesh& mesh, const Camera& camera,
                          const Isometry3d& camera_T_object);

}  // namespace blort
