#include "blort/gl/mesh_corners.h"

#include <algorithm>

namespace blort::gl {

std::vector<Corner> buildCorners(const Mesh& mesh) {
  std::vector<Corner> corners;
  corners.reserve(mesh.triangles.size() * 3);
  const bool has_uvs = mesh.triangle_uvs.size() == mesh.triangles.size();
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3f n = mesh.triangleNormal(t);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3f& p = mesh.vertices[mesh.triangles[t][k]];
      const Eigen::Vector2f uv = has_uvs ? mesh.triangle_uvs[t][k] : Eigen::Vector2f::Zero();
      corners.push_back({{p.x(), p.y(), p.z()},
                         {uv.x(), uv.y()},
                         static_cast<int32_t>(mesh.triangle_face[t]),
                         {n.x(), n.y(), n.z()}});
    }
  }
  return corners;
}

size_t faceSlots(const Mesh& mesh) {
  size_t slots = std::max<size_t>(mesh.faceCount(), 1);
  for (uint32_t f : mesh.triangle_face) slots = std::max<size_t>(slots, f + 1);
  return slots;
}

}  // namespace blort::gl
