#include "blort/recognizer/mesh_geometry.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace blort {

cv::Mat projectSilhouette(const Mesh& mesh, const Camera& camera,
                          const Isometry3d& camera_T_object) {
  cv::Mat mask = cv::Mat::zeros(camera.height(), camera.width(), CV_8U);
  std::vector<Eigen::Vector3d> in_camera(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    in_camera[i] = camera_T_object * mesh.vertices[i].cast<double>();
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3d& a = in_camera[tri[0]];
    const Eigen::Vector3d& b = in_camera[tri[1]];
    const Eigen::Vector3d& c = in_camera[tri[2]];
    if (a.z() <= 1e-3 || b.z() <= 1e-3 || c.z() <= 1e-3) continue;
    // Back faces lie under front faces of a closed mesh; drawing both keeps open meshes whole.
    cv::Point poly[3];
    const Eigen::Vector3d* corners[3] = {&a, &b, &c};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d p = camera.project(*corners[k]);
      if (!p.allFinite() || std::abs(p.x()) > 1e5 || std::abs(p.y()) > 1e5) return mask;
      poly[k] = cv::Point(static_cast<int>(std::lround(p.x() * 16)),
                          static_cast<int>(std::lround(p.y() * 16)));
    }
    cv::fillConvexPoly(mask, poly, 3, cv::Scalar(255), cv::LINE_8, 4);
  }
  return mask;
}

std::optional<RayHit> intersectRay(const Mesh& mesh, const Eigen::Vector3f& origin,
                                   const Eigen::Vector3f& direction) {
  std::optional<RayHit> best;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    // Moller-Trumbore.
    const Eigen::Vector3f& v0 = mesh.vertices[mesh.triangles[t][0]];
    const Eigen::Vector3f e1 = mesh.vertices[mesh.triangles[t][1]] - v0;
    const Eigen::Vector3f e2 = mesh.vertices[mesh.triangles[t][2]] - v0;
    const Eigen::Vector3f p = direction.cross(e2);
    const float det = e1.dot(p);
    if (std::abs(det) < 1e-12f) continue;
    const float inv = 1.f / det;
    const Eigen::Vector3f s = origin - v0;
    const float u = s.dot(p) * inv;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3f q = s.cross(e1);
    const float v = direction.dot(q) * inv;
    if (v < 0 || u + v > 1) continue;
    const float dist = e2.dot(q) * inv;
    if (dist <= 1e-6f || (best && dist >= best->distance)) continue;
    best = RayHit{dist, t, origin + dist * direction};
  }
  return best;
}

}  // namespace blort
