#include "blort/core/mesh.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

#include "blort/core/error.h"

namespace blort {

namespace {

/// True when the vertices lie on rings about the axis through `centre` along `axis` (see
/// rotationalSymmetryAxis). `tolerance` in metres.
bool verticesFormRings(const std::vector<Eigen::Vector3f>& vertices, const Eigen::Vector3f& centre,
                       const Eigen::Vector3f& axis, float tolerance) {
  struct Sample {
    float height, radius, angle;
  };
  const Eigen::Vector3f u = axis.unitOrthogonal(), w = axis.cross(u);
  std::vector<Sample> samples;
  samples.reserve(vertices.size());
  for (const Eigen::Vector3f& v : vertices) {
    const Eigen::Vector3f d = v - centre;
    const float h = d.dot(axis);
    samples.push_back({h, (d - h * axis).norm(), std::atan2(d.dot(w), d.dot(u))});
  }
  std::sort(samples.begin(), samples.end(), [](const Sample& a, const Sample& b) {
    return a.height != b.height ? a.height < b.height : a.radius < b.radius;
  });
  // Rings: runs of vertices at one height (consecutive heights within the tolerance), sorted by
  // radius; within a ring every radius must repeat on at least 8 vertices, except on the axis.
  size_t begin = 0;
  int rings = 0;
  while (begin < samples.size()) {
    size_t end = begin + 1;
    while (end < samples.size() && samples[end].height - samples[end - 1].height <= tolerance)
      ++end;
    std::sort(samples.begin() + begin, samples.begin() + end,
              [](const Sample& a, const Sample& b) { return a.radius < b.radius; });
    for (size_t i = begin; i < end;) {
      size_t j = i + 1;
      while (j < end && samples[j].radius - samples[j - 1].radius <= tolerance) ++j;
      if (samples[i].radius > tolerance) {
        // At least 8 vertices all around: no gap of more than 90 deg between their angles.
        if (j - i < 8) return false;
        std::vector<float> angles;
        for (size_t k = i; k < j; ++k) angles.push_back(samples[k].angle);
        std::sort(angles.begin(), angles.end());
        float widest = angles.front() + 2.0f * static_cast<float>(M_PI) - angles.back();
        for (size_t k = 1; k < angles.size(); ++k)
          widest = std::max(widest, angles[k] - angles[k - 1]);
        if (widest > 0.5f * static_cast<float>(M_PI)) return false;
      }
      i = j;
    }
    ++rings;
    begin = end;
  }
  return rings >= 2;
}

/// The mesh's vertex positions without duplicates (loaders split vertices at UV seams and
/// face borders), merged on a grid of `cell` metres.
std::vector<Eigen::Vector3f> distinctPositions(const std::vector<Eigen::Vector3f>& vertices,
                                               float cell) {
  std::vector<Eigen::Vector3f> out;
  std::vector<std::pair<std::array<long long, 3>, size_t>> keyed;
  keyed.reserve(vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3f& v = vertices[i];
    keyed.push_back(
        {{std::llround(v.x() / cell), std::llround(v.y() / cell), std::llround(v.z() / cell)}, i});
  }
  std::sort(keyed.begin(), keyed.end());
  for (size_t i = 0; i < keyed.size(); ++i)
    if (i == 0 || keyed[i].first != keyed[i - 1].first) out.push_back(vertices[keyed[i].second]);
  return out;
}

}  // namespace

std::optional<SymmetryAxis> rotationalSymmetryAxis(const Mesh& mesh, double tolerance_rel) {
  const float tolerance = static_cast<float>(tolerance_rel * 2.0 * mesh.boundingRadius());
  if (!(tolerance > 0)) return std::nullopt;
  const std::vector<Eigen::Vector3f> vertices = distinctPositions(mesh.vertices, 0.25f * tolerance);
  if (vertices.size() < 16) return std::nullopt;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& v : vertices) mean += v.cast<double>();
  mean /= static_cast<double>(vertices.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3f& v : vertices) {
    const Eigen::Vector3d d = v.cast<double>() - mean;
    scatter += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(scatter);
  // The symmetry axis of a symmetric shape is one of its principal axes (the one whose moment
  // differs from the two equal others); each is tried.
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3f axis = pca.eigenvectors().col(k).cast<float>().normalized();
    if (verticesFormRings(vertices, mean.cast<float>(), axis, tolerance))
      return SymmetryAxis{mean.cast<float>(), axis};
  }
  return std::nullopt;
}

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
