// Procedural box and cylinder models with a documented texture-atlas layout.
//
// Box atlas: 3 columns x 2 rows of equal cells, side order +X, -X, +Y (row 0), -Y, +Z, -Z (row 1).
// Each cell shows its side as seen from outside, upright: for the four vertical sides image "up"
// is +z; the top (+Z) is seen from above with -Y at the bottom of the cell, the bottom (-Z) seen
// from below with -Y at the top. Cells have the same pixel size whatever the side's size, so a
// texture meant to look undistorted draws each cell's content with that side's aspect ratio.
//
// Cylinder atlas: the upper half (v in [0, 0.5]) is the side label, u = angle / 2pi measured
// from +x towards +y (counter-clockwise seen from +z), v = 0 at the top rim (z = +h/2). The lower
// half holds two discs inscribed in square-ish cells: the top cap (+Z, seen from above, +x right,
// +y up) in u in [0, 0.5], the bottom cap (-Z, seen from below, +x right, +y down) in
// u in [0.5, 1].
#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/core/mesh.h"

namespace blort {
namespace {

/// Accepts 8-bit grey, BGR or BGRA textures and returns BGR (empty stays empty).
cv::Mat toBgr(const cv::Mat& texture, const char* who) {
  if (texture.empty()) return cv::Mat();
  if (texture.depth() != CV_8U) throw Error(std::string(who) + ": texture must be 8-bit");
  cv::Mat bgr;
  switch (texture.channels()) {
    case 1:
      cv::cvtColor(texture, bgr, cv::COLOR_GRAY2BGR);
      break;
    case 3:
      bgr = texture.clone();
      break;
    case 4:
      cv::cvtColor(texture, bgr, cv::COLOR_BGRA2BGR);
      break;
    default:
      throw Error(std::string(who) + ": texture must have 1, 3 or 4 channels");
  }
  return bgr;
}

/// Appends one triangle of face `face`.
void addTriangle(Mesh& m, std::array<uint32_t, 3> tri, std::array<Eigen::Vector2f, 3> uv,
                 uint32_t face) {
  m.triangles.push_back(tri);
  m.triangle_uvs.push_back(uv);
  m.triangle_face.push_back(face);
}

/// One box side: outward normal, image right and image down directions (right x down = -normal).
struct BoxSide {
  Eigen::Vector3f n, right, down;
};

}  // namespace

Mesh makeBox(const Eigen::Vector3f& extents, const cv::Mat& texture) {
  if (!(extents.minCoeff() > 0) || !extents.allFinite())
    throw Error("makeBox: extents must be positive and finite");
  Mesh m;
  m.name = "box";
  m.texture = toBgr(texture, "makeBox");
  const bool textured = !m.texture.empty();
  const Eigen::Vector3f h = 0.5f * extents;
  for (int i = 0; i < 8; ++i)  // corner index bits: x, y, z positive
    m.vertices.emplace_back(i & 1 ? h.x() : -h.x(), i & 2 ? h.y() : -h.y(), i & 4 ? h.z() : -h.z());
  const Eigen::Vector3f X = Eigen::Vector3f::UnitX(), Y = Eigen::Vector3f::UnitY(),
                        Z = Eigen::Vector3f::UnitZ();
  const BoxSide sides[6] = {{X, Y, -Z},  {-X, -Y, -Z}, {Y, -X, -Z},
                            {-Y, X, -Z}, {Z, X, -Y},   {-Z, X, Y}};
  // Half a texel inset keeps bilinear lookups at a side's border out of the neighbouring cell.
  const float in_u = textured ? 0.5f / m.texture.cols : 0.f;
  const float in_v = textured ? 0.5f / m.texture.rows : 0.f;
  for (uint32_t f = 0; f < 6; ++f) {
    const BoxSide& s = sides[f];
    const int col = f % 3, row = f / 3;
    std::array<uint32_t, 4> ids;
    std::array<Eigen::Vector2f, 4> uvs;
    // Corners (a, b) in image terms (right, down), listed counter-clockwise seen from outside.
    const int ab[4][2] = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};
    for (int c = 0; c < 4; ++c) {
      const Eigen::Vector3f p =
          h.cwiseProduct(s.n + (2 * ab[c][0] - 1) * s.right + (2 * ab[c][1] - 1) * s.down);
      ids[c] = (p.x() > 0 ? 1 : 0) | (p.y() > 0 ? 2 : 0) | (p.z() > 0 ? 4 : 0);
      const float u = ab[c][0] ? (col + 1) / 3.f - in_u : col / 3.f + in_u;
      const float v = ab[c][1] ? (row + 1) / 2.f - in_v : row / 2.f + in_v;
      uvs[c] = Eigen::Vector2f(u, v);
    }
    addTriangle(m, {ids[0], ids[1], ids[2]}, {uvs[0], uvs[1], uvs[2]}, f);
    addTriangle(m, {ids[0], ids[2], ids[3]}, {uvs[0], uvs[2], uvs[3]}, f);
    m.face_textured.push_back(textured);
  }
  return m;
}

Mesh makeCylinder(float radius, float height, int segments, const cv::Mat& texture) {
  if (!(radius > 0) || !(height > 0) || !std::isfinite(radius) || !std::isfinite(height))
    throw Error("makeCylinder: radius and height must be positive and finite");
  if (segments < 3) throw Error("makeCylinder: needs at least 3 segments");
  Mesh m;
  m.name = "cylinder";
  m.texture = toBgr(texture, "makeCylinder");
  const bool textured = !m.texture.empty();
  const uint32_t S = static_cast<uint32_t>(segments);
  // Vertices: bottom rim 0..S-1, top rim S..2S-1, bottom centre 2S, top centre 2S+1.
  std::vector<Eigen::Vector2f> rim(S);
  for (uint32_t s = 0; s < S; ++s) {
    const double t = 2.0 * M_PI * s / S;
    rim[s] = Eigen::Vector2f(float(std::cos(t)), float(std::sin(t)));
  }
  for (float z : {-0.5f * height, 0.5f * height})
    for (uint32_t s = 0; s < S; ++s)
      m.vertices.emplace_back(radius * rim[s].x(), radius * rim[s].y(), z);
  m.vertices.emplace_back(0.f, 0.f, -0.5f * height);
  m.vertices.emplace_back(0.f, 0.f, 0.5f * height);
  const uint32_t bottom_centre = 2 * S, top_centre = 2 * S + 1;

  const float in_v = textured ? 0.5f / m.texture.rows : 0.f;
  const float v_top = in_v, v_bottom = 0.5f - in_v;
  for (uint32_t s = 0; s < S; ++s) {  // side quads: bottom s, bottom s+1, top s+1, top s
    const uint32_t s1 = (s + 1) % S;
    const float u0 = float(s) / S, u1 = float(s + 1) / S;  // u = 1 at the seam, not 0
    const Eigen::Vector2f b0(u0, v_bottom), b1(u1, v_bottom), t0(u0, v_top), t1(u1, v_top);
    addTriangle(m, {s, s1, S + s1}, {b0, b1, t1}, s);
    addTriangle(m, {s, S + s1, S + s}, {b0, t1, t0}, s);
    m.face_textured.push_back(textured);
  }
  // Caps: discs inscribed in the lower half; top cap left cell, bottom cap right cell.
  auto capUv = [](const Eigen::Vector2f& d, float u_cell, float y_sign) {
    return Eigen::Vector2f(u_cell + 0.25f * (1 + d.x()), 0.5f + 0.25f * (1 - y_sign * d.y()));
  };
  const Eigen::Vector2f top_mid(0.25f, 0.75f), bottom_mid(0.75f, 0.75f);
  for (uint32_t s = 0; s < S; ++s) {
    const uint32_t s1 = (s + 1) % S;
    addTriangle(m, {top_centre, S + s, S + s1},
                {top_mid, capUv(rim[s], 0.f, 1.f), capUv(rim[s1], 0.f, 1.f)}, S);
    addTriangle(m, {bottom_centre, s1, s},
                {bottom_mid, capUv(rim[s1], 0.5f, -1.f), capUv(rim[s], 0.5f, -1.f)}, S + 1);
  }
  m.face_textured.push_back(textured);
  m.face_textured.push_back(textured);
  return m;
}

namespace {

/// Appends `part`'s vertices (moved by into_T_part) and triangles to `into`, its faces numbered
/// after `into`'s; `uv_of` maps each triangle's UVs (into a shared atlas), `textured` says
/// whether the part's textured faces stay textured.
template <class UvMap>
void appendGeometry(Mesh& into, const Mesh& part, const Eigen::Isometry3f& into_T_part, UvMap uv_of,
                    bool textured) {
  const auto vertex_offset = static_cast<uint32_t>(into.vertices.size());
  const auto face_offset = static_cast<uint32_t>(into.faceCount());
  for (const Eigen::Vector3f& v : part.vertices) into.vertices.push_back(into_T_part * v);
  for (size_t t = 0; t < part.triangles.size(); ++t) {
    const auto& tri = part.triangles[t];
    addTriangle(into, {tri[0] + vertex_offset, tri[1] + vertex_offset, tri[2] + vertex_offset},
                uv_of(part.triangle_uvs[t]), part.triangle_face[t] + face_offset);
  }
  for (size_t f = 0; f < part.faceCount(); ++f)
    into.face_textured.push_back(part.face_textured[f] && textured);
}

}  // namespace

void appendMesh(Mesh& into, const Mesh& part, const Eigen::Isometry3f& into_T_part) {
  const bool into_empty = into.vertices.empty() && into.faceCount() == 0;
  if (into_empty) {
    into.texture = part.texture;
  } else if (into.texture.empty() != part.texture.empty() ||
             (!into.texture.empty() && (into.texture.size() != part.texture.size() ||
                                        cv::norm(into.texture, part.texture, cv::NORM_INF) != 0))) {
    throw Error("appendMesh: '" + part.name + "' does not share the texture atlas of '" +
                into.name + "'");
  }
  appendGeometry(
      into, part, into_T_part, [](const std::array<Eigen::Vector2f, 3>& uv) { return uv; }, true);
}

Mesh mergeMeshes(const std::vector<MeshPart>& parts, const std::string& name) {
  std::vector<cv::Mat> images;
  std::vector<int> tile_of_part(parts.size(), -1);
  for (size_t i = 0; i < parts.size(); ++i) {
    parts[i].mesh.validate();
    if (parts[i].mesh.texture.empty()) continue;
    tile_of_part[i] = static_cast<int>(images.size());
    images.push_back(toBgr(parts[i].mesh.texture, "mergeMeshes"));
  }
  Mesh merged;
  merged.name = name;
  std::vector<cv::Rect> tiles;
  merged.texture = packTextureAtlas(images, tiles);
  const float atlas_w = static_cast<float>(merged.texture.cols);
  const float atlas_h = static_cast<float>(merged.texture.rows);
  for (size_t i = 0; i < parts.size(); ++i) {
    const bool has_tile = tile_of_part[i] >= 0;
    const cv::Rect tile = has_tile ? tiles[static_cast<size_t>(tile_of_part[i])] : cv::Rect();
    auto to_atlas = [&](std::array<Eigen::Vector2f, 3> uv) {
      for (Eigen::Vector2f& c : uv)
        c = has_tile ? Eigen::Vector2f((tile.x + c.x() * tile.width) / atlas_w,
                                       (tile.y + c.y() * tile.height) / atlas_h)
                     : Eigen::Vector2f::Zero();
      return uv;
    };
    appendGeometry(merged, parts[i].mesh, parts[i].into_T_part, to_atlas, has_tile);
  }
  merged.validate();
  return merged;
}

Mesh makeBlockScene(int blocks_per_side, float footprint_m, unsigned seed, const cv::Mat& texture) {
  if (blocks_per_side < 1 || blocks_per_side > 64)
    throw Error("makeBlockScene: blocks_per_side must be 1..64");
  if (!(footprint_m > 0) || !std::isfinite(footprint_m))
    throw Error("makeBlockScene: footprint must be positive and finite");
  Mesh scene;
  scene.name = "block_scene";
  const float cell = footprint_m / blocks_per_side;
  const cv::Mat atlas = toBgr(texture, "makeBlockScene");
  // Deterministic heights from a small LCG: the scene must be the same on every machine.
  uint32_t state = seed * 2654435761u + 1u;
  auto uniform = [&state]() {
    state = state * 1664525u + 1013904223u;
    return static_cast<float>(state >> 8) / static_cast<float>(1u << 24);
  };
  for (int row = 0; row < blocks_per_side; ++row)
    for (int col = 0; col < blocks_per_side; ++col) {
      // Blocks slightly smaller than their cell, so neighbouring sides stay separate polygons.
      const float height = cell * (0.5f + 2.5f * uniform());
      const Mesh block = makeBox(Eigen::Vector3f(0.8f * cell, 0.8f * cell, height), atlas);
      Eigen::Isometry3f scene_T_block = Eigen::Isometry3f::Identity();
      scene_T_block.translation() =
          Eigen::Vector3f((col + 0.5f) * cell - 0.5f * footprint_m,
                          (row + 0.5f) * cell - 0.5f * footprint_m, 0.5f * height);
      appendMesh(scene, block, scene_T_block);
    }
  scene.name = "block_scene";
  return scene;
}

}  // namespace blort
