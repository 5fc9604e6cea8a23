#include "blort/core/mesh.h"

#include <cmath>

#include "blort/core/error.h"

namespace blort {

Eigen::Vector3f Mesh::triangleNormal(size_t t) const {
  const auto& tri = triangles[t];
  const Eigen::Vector3f n =
      (vertices[tri[1]] - vertices[tri[0]]).cross(vertices[tri[2]] - vertices[tri[0]]);
  const float len = n.norm();
  return len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f::UnitZ();
}

Eigen::Vector3f Mesh::boundingCenter() const {
  if (vertices.empty()) return Eigen::Vector3f::Zero();
  Eigen::Vector3f lo = vertices[0], hi = vertices[0];
  for (const auto& v : vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return 0.5f * (lo + hi);
}

float Mesh::boundingRadius() const {
  const Eigen::Vector3f c = boundingCenter();
  float r = 0;
  for (const auto& v : vertices) r = std::max(r, (v - c).norm());
  return r;
}

void Mesh::validate() const {
  const std::string who = "model '" + name + "': ";
  if (triangles.empty()) throw Error(who + "has no triangles");
  if (triangle_uvs.size() != triangles.size() || triangle_face.size() != triangles.size())
    throw Error(who + "per-triangle arrays disagree in size");
  for (const auto& v : vertices)
    if (!v.allFinite()) throw Error(who + "has non-finite vertex coordinates");
  for (size_t t = 0; t < triangles.size(); ++t) {
    for (uint32_t i : triangles[t])
      if (i >= vertices.size()) throw Error(who + "triangle index out of range");
    if (triangle_face[t] >= face_textured.size()) throw Error(who + "face id out of range");
    for (const auto& uv : triangle_uvs[t])
      if (!uv.allFinite()) throw Error(who + "has non-finite texture coordinates");
  }
  bool any_textured = false;
  for (bool b : face_textured) any_textured = any_textured || b;
  if (any_textured && (texture.empty() || texture.type() != CV_8UC3))
    throw Error(who + "has textured faces but no 8-bit BGR texture");
}

}  // namespace blort
