// Geometry (crease and boundary) edges of a mesh, for edge-based likelihoods and overlays.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <unordered_map>

#include "blort/core/mesh.h"

namespace blort {
namespace {

/// Maps each vertex to the first vertex at exactly the same position, so that meshes that
/// duplicate corners (e.g. per-side vertices) still have connected edges.
std::vector<uint32_t> weldedIds(const std::vector<Eigen::Vector3f>& vertices) {
  std::map<std::array<uint32_t, 3>, uint32_t> first;
  std::vector<uint32_t> ids(vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3f q = vertices[i] + Eigen::Vector3f::Zero();  // -0 -> +0
    std::array<uint32_t, 3> key;
    std::memcpy(key.data(), q.data(), sizeof(key));
    ids[i] = first.emplace(key, uint32_t(i)).first->second;
  }
  return ids;
}

/// One use of an undirected edge by a triangle, in that triangle's (counter-clockwise) direction.
struct EdgeUse {
  uint32_t triangle;
  uint32_t from, to;  // original vertex indices
};

/// Distance of triangle t's vertex opposite the edge (from, to) from the edge's line.
float oppositeHeight(const Mesh& mesh, uint32_t t, uint32_t from, uint32_t to) {
  const auto& tri = mesh.triangles[t];
  const auto& V = mesh.vertices;
  uint32_t third = tri[0];
  for (int c = 0; c < 3; ++c)
    if (tri[c] != from && tri[c] != to) third = tri[c];
  const Eigen::Vector3f edge = V[to] - V[from];
  const float length = edge.norm();
  return length > 0 ? (V[third] - V[from]).cross(edge).norm() / length : 0.0f;
}

/// Unit normals of the triangles (zero for degenerate ones) and, per undirected edge of welded
/// vertices, every use of it by a non-degenerate triangle, in a deterministic order.
struct EdgeAdjacency {
  std::vector<Eigen::Vector3f> normals;
  std::map<std::pair<uint32_t, uint32_t>, std::vector<EdgeUse>> uses;
};

EdgeAdjacency edgeAdjacency(const Mesh& mesh) {
  const std::vector<uint32_t> weld = weldedIds(mesh.vertices);
  const auto& V = mesh.vertices;
  EdgeAdjacency out;
  out.normals.assign(mesh.triangles.size(), Eigen::Vector3f::Zero());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3f n = (V[tri[1]] - V[tri[0]]).cross(V[tri[2]] - V[tri[0]]);
    if (!(n.norm() > 0)) continue;
    out.normals[t] = n.normalized();
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = tri[c], b = tri[(c + 1) % 3];
      const uint32_t wa = weld[a], wb = weld[b];
      if (wa == wb) continue;
      out.uses[{std::min(wa, wb), std::max(wa, wb)}].push_back({uint32_t(t), a, b});
    }
  }
  return out;
}

}  // namespace

/// For each undirected edge: a boundary edge (one triangle) is always reported; an edge shared by
/// triangles of different faces is reported when some pair's normals differ by more than the
/// crease angle. Edge a -> b runs as in its first triangle, so normal_left is that triangle's
/// (outward, counter-clockwise) face and normal_right the other's. Degenerate triangles are
/// ignored. Output order is deterministic (sorted by welded vertex ids).
std::vector<GeometryEdge> creaseEdges(const Mesh& mesh, double crease_angle_rad) {
  const auto& V = mesh.vertices;
  const EdgeAdjacency adjacency = edgeAdjacency(mesh);
  const std::vector<Eigen::Vector3f>& normals = adjacency.normals;
  const float cos_crease = float(std::cos(crease_angle_rad));
  std::vector<GeometryEdge> out;
  for (const auto& [key, list] : adjacency.uses) {
    const EdgeUse& first = list[0];
    const Eigen::Vector3f& n0 = normals[first.triangle];
    GeometryEdge e{V[first.from], V[first.to], n0, n0};
    e.width_left = e.width_right = oppositeHeight(mesh, first.triangle, first.from, first.to);
    if (list.size() == 1) {  // boundary edge
      out.push_back(e);
      continue;
    }
    bool crease = false;
    for (size_t i = 0; i < list.size() && !crease; ++i) {
      for (size_t j = i + 1; j < list.size() && !crease; ++j) {
        const uint32_t ti = list[i].triangle, tj = list[j].triangle;
        if (mesh.triangle_face[ti] == mesh.triangle_face[tj]) continue;  // inside one polygon
        if (normals[ti].dot(normals[tj]) < cos_crease) {
          crease = true;
          e.normal_left = normals[ti];
          e.normal_right = normals[tj];
          e.a = V[list[i].from];
          e.b = V[list[i].to];
          e.width_left = oppositeHeight(mesh, ti, list[i].from, list[i].to);
          e.width_right = oppositeHeight(mesh, tj, list[j].from, list[j].to);
        }
      }
    }
    if (crease) out.push_back(e);
  }
  return out;
}

std::vector<bool> facesOnCurvedSurface(const Mesh& mesh, double max_fold_rad) {
  const EdgeAdjacency adjacency = edgeAdjacency(mesh);
  // A fold of less than half a degree is a flat surface split into polygons, not a curve.
  const float cos_flat = float(std::cos(0.5 * M_PI / 180.0));
  const float cos_fold = float(std::cos(max_fold_rad));
  std::vector<bool> curved(mesh.faceCount(), false);
  for (const auto& [key, list] : adjacency.uses)
    for (size_t i = 0; i < list.size(); ++i)
      for (size_t j = i + 1; j < list.size(); ++j) {
        const uint32_t ti = list[i].triangle, tj = list[j].triangle;
        const uint32_t fi = mesh.triangle_face[ti], fj = mesh.triangle_face[tj];
        if (fi == fj) continue;
        const float c = adjacency.normals[ti].dot(adjacency.normals[tj]);
        if (c >= cos_fold && c < cos_flat) curved[fi] = curved[fj] = true;
      }
  return curved;
}

}  // namespace blort
