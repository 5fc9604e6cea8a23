#pragma once
// CPU geometry on meshes used by learning and recognition: projected silhouettes and rays.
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

/// First intersection of a ray with the mesh (object frame).
struct RayHit {
  float distance = 0;   ///< along the unit ray direction (metres)
  size_t triangle = 0;  ///< index into mesh.triangles
  Eigen::Vector3f point = Eigen::Vector3f::Zero();
};

/// Nearest hit (distance > 0) of origin + t * direction (unit) with any triangle, either side.
std::optional<RayHit> intersectRay(const Mesh& mesh, const Eigen::Vector3f& origin,
                                   const Eigen::Vector3f& direction);

}  // namespace blort
