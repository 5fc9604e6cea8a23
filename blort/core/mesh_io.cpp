// Model file I/O: assimp formats (OBJ, PLY, glTF/GLB, ...), ViSP .cao, and OBJ + MTL + PNG export.
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <unordered_map>

#include "blort/core/error.h"
#include "blort/core/mesh.h"

namespace blort {
namespace fs = std::filesystem;

namespace {

// ------------------------------------------------------------------------------------------------
// Shared mesh assembly: vertex welding, polygon triangulation, face bookkeeping.
// ------------------------------------------------------------------------------------------------

/// Welds exactly equal positions into one vertex so that neighbouring polygons share indices
/// (needed for crease edges and orientation checks; UVs live per triangle corner anyway).
class VertexWelder {
 public:
  explicit VertexWelder(std::vector<Eigen::Vector3f>& vertices) : vertices_(vertices) {}

  uint32_t add(const Eigen::Vector3f& p) {
    // "+ 0.0f" maps -0 to +0 so that both signs of zero weld.
    const Eigen::Vector3f q(p.x() + 0.0f, p.y() + 0.0f, p.z() + 0.0f);
    Key key;
    std::memcpy(key.bits.data(), q.data(), sizeof(key.bits));
    auto [it, inserted] = index_.emplace(key, static_cast<uint32_t>(vertices_.size()));
    if (inserted) vertices_.push_back(q);
    return it->second;
  }

 private:
  struct Key {
    std::array<uint32_t, 3> bits;
    bool operator==(const Key& o) const { return bits == o.bits; }
  };
  struct KeyHash {
    size_t operator()(const Key& k) const {
      return (size_t(k.bits[0]) * 73856093u) ^ (size_t(k.bits[1]) * 19349663u) ^
             (size_t(k.bits[2]) * 83492791u);
    }
  };
  std::vector<Eigen::Vector3f>& vertices_;
  std::unordered_map<Key, uint32_t, KeyHash> index_;
};

/// Newell normal of a polygon (not normalised); robust for non-planar and concave polygons.
Eigen::Vector3f newellNormal(const std::vector<Eigen::Vector3f>& pts) {
  Eigen::Vector3f n = Eigen::Vector3f::Zero();
  for (size_t i = 0; i < pts.size(); ++i) n += pts[i].cross(pts[(i + 1) % pts.size()]);
  return n;
}

/// Ear-clipping triangulation of a simple polygon (corners in order). Returns corner-index
/// triples with the polygon's winding. Collinear corners are dropped; when no ear is found
/// (self-intersecting input) the rest is fanned so that no area is lost.
std::vector<std::array<int, 3>> triangulatePolygon(const std::vector<Eigen::Vector3f>& pts) {
  std::vector<std::array<int, 3>> out;
  const int n = static_cast<int>(pts.size());
  if (n < 3) return out;
  if (n == 3) return {{0, 1, 2}};
  const Eigen::Vector3f normal = newellNormal(pts);
  if (normal.norm() <= 0) return out;
  // Project onto the polygon plane with u x v = normal, so the 2D polygon is counter-clockwise.
  const Eigen::Vector3f w = normal.normalized();
  const Eigen::Vector3f u = w.unitOrthogonal();
  const Eigen::Vector3f v = w.cross(u);
  std::vector<Eigen::Vector2d> p(n);
  double extent = 0;
  for (int i = 0; i < n; ++i) {
    p[i] = Eigen::Vector2d(pts[i].dot(u), pts[i].dot(v));
    extent = std::max(extent, (p[i] - p[0]).norm());
  }
  const double eps = 1e-12 * extent * extent;
  auto cross2 = [&](int a, int b, int c) {
    const Eigen::Vector2d ab = p[b] - p[a], ac = p[c] - p[a];
    return ab.x() * ac.y() - ab.y() * ac.x();
  };
  std::vector<int> ring(n);
  for (int i = 0; i < n; ++i) ring[i] = i;
  auto isEar = [&](size_t k) {
    const size_t m = ring.size();
    const int a = ring[(k + m - 1) % m], b = ring[k], c = ring[(k + 1) % m];
    if (cross2(a, b, c) <= eps) return false;  // reflex or flat corner
    for (int q : ring) {
      if (q == a || q == b || q == c) continue;
      if (cross2(a, b, q) >= 0 && cross2(b, c, q) >= 0 && cross2(c, a, q) >= 0) return false;
    }
    return true;
  };
  while (ring.size() > 3) {
    const size_t m = ring.size();
    bool clipped = false;
    // Trying corner 1 first makes a convex polygon come out as the fan from corner 0.
    for (size_t i = 0; i < m && !clipped; ++i) {
      const size_t k = (i + 1) % m;
      const int a = ring[(k + m - 1) % m], b = ring[k], c = ring[(k + 1) % m];
      if (std::abs(cross2(a, b, c)) <= eps) {  // collinear corner: no triangle, just drop it
        ring.erase(ring.begin() + k);
        clipped = true;
      } else if (isEar(k)) {
        out.push_back({a, b, c});
        ring.erase(ring.begin() + k);
        clipped = true;
      }
    }
    if (!clipped) break;
  }
  if (ring.size() == 3) {
    if (std::abs(cross2(ring[0], ring[1], ring[2])) > eps)
      out.push_back({ring[0], ring[1], ring[2]});
  } else {  // stuck on a self-intersecting polygon: fan the rest
    for (size_t k = 1; k + 1 < ring.size(); ++k) out.push_back({ring[0], ring[k], ring[k + 1]});
  }
  return out;
}

/// Builds a Mesh polygon by polygon; keeps a per-triangle source-texture index (-1: none) that
/// the atlas packer uses to remap UVs.
struct MeshAssembler {
  Mesh mesh;
  VertexWelder welder{mesh.vertices};  // refers to mesh: never copy an assembler
  std::vector<int> triangle_texture;

  MeshAssembler() = default;
  MeshAssembler(const MeshAssembler&) = delete;
  MeshAssembler& operator=(const MeshAssembler&) = delete;

  uint32_t vertex(const Eigen::Vector3f& p) { return welder.add(p); }

  /// Adds one polygon (welded vertex ids, optional per-corner UVs) as one face.
  void addPolygon(const std::vector<uint32_t>& ids, const std::vector<Eigen::Vector2f>& uvs,
                  int texture) {
    std::vector<Eigen::Vector3f> pts;
    for (uint32_t id : ids) pts.push_back(mesh.vertices[id]);
    const auto tris = triangulatePolygon(pts);
    if (tris.empty()) return;  // degenerate polygon: nothing to render
    const uint32_t face = static_cast<uint32_t>(mesh.face_textured.size());
    mesh.face_textured.push_back(texture >= 0);
    for (const auto& t : tris) {
      std::array<Eigen::Vector2f, 3> uv;
      for (int c = 0; c < 3; ++c) uv[c] = uvs.empty() ? Eigen::Vector2f::Zero() : uvs[t[c]];
      pushTriangle({ids[t[0]], ids[t[1]], ids[t[2]]}, uv, face, texture);
    }
  }

  void pushTriangle(const std::array<uint32_t, 3>& tri, const std::array<Eigen::Vector2f, 3>& uv,
                    uint32_t face, int texture) {
    mesh.triangles.push_back(tri);
    mesh.triangle_uvs.push_back(uv);
    mesh.triangle_face.push_back(face);
    triangle_texture.push_back(texture);
  }
};

uint64_t edgeKey(uint32_t a, uint32_t b) {
  return (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
}

// ------------------------------------------------------------------------------------------------
// Coplanar merging of triangle-only input (glTF, triangulated OBJ/PLY).
// ------------------------------------------------------------------------------------------------

/// A triangle from a triangle-only source, before face ids are known.
struct SoupTriangle {
  std::array<uint32_t, 3> ids;
  std::array<Eigen::Vector2f, 3> uvs;
};

/// Groups edge-adjacent triangles whose normals agree with the group's first triangle within
/// ~0.1 deg into one face, so that a triangulated box side is still one polygon. Comparing with
/// the seed (not the neighbour) keeps gently curved surfaces from collapsing into one face.
void addMergedTriangles(MeshAssembler& as, const std::vector<SoupTriangle>& soup, int texture) {
  const auto& V = as.mesh.vertices;
  std::vector<Eigen::Vector3f> normals(soup.size());
  std::unordered_map<uint64_t, std::vector<uint32_t>> by_edge;
  for (size_t t = 0; t < soup.size(); ++t) {
    const auto& id = soup[t].ids;
    const Eigen::Vector3f n = (V[id[1]] - V[id[0]]).cross(V[id[2]] - V[id[0]]);
    normals[t] = n.norm() > 0 ? Eigen::Vector3f(n.normalized()) : Eigen::Vector3f::Zero();
    for (int c = 0; c < 3; ++c) by_edge[edgeKey(id[c], id[(c + 1) % 3])].push_back(uint32_t(t));
  }
  const float cos_tol = std::cos(0.1f * float(M_PI) / 180.0f);
  std::vector<bool> done(soup.size(), false);
  for (size_t seed = 0; seed < soup.size(); ++seed) {
    if (done[seed]) continue;
    const uint32_t face = static_cast<uint32_t>(as.mesh.face_textured.size());
    as.mesh.face_textured.push_back(texture >= 0);
    std::vector<uint32_t> stack{uint32_t(seed)};
    done[seed] = true;
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      as.pushTriangle(soup[t].ids, soup[t].uvs, face, texture);
      if (normals[seed].isZero()) continue;  // degenerate seed stays alone
      for (int c = 0; c < 3; ++c) {
        for (uint32_t nb : by_edge[edgeKey(soup[t].ids[c], soup[t].ids[(c + 1) % 3])]) {
          if (done[nb] || normals[nb].dot(normals[seed]) < cos_tol) continue;
          done[nb] = true;
          stack.push_back(nb);
        }
      }
    }
  }
}

// ------------------------------------------------------------------------------------------------
// Textures: loading (external / embedded) and shelf packing into one atlas.
// ------------------------------------------------------------------------------------------------

std::string oneLine(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  std::replace(s.begin(), s.end(), '\r', ' ');
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

std::string fileError(const std::string& path, const std::string& problem) {
  return "mesh file '" + path + "': " + problem;
}

/// Decodes an assimp embedded texture (compressed bytes or raw BGRA texels) to CV_8UC3.
cv::Mat decodeEmbedded(const aiTexture& tex, const std::string& model_path) {
  cv::Mat image;
  if (tex.mHeight == 0) {
    const cv::Mat bytes(1, static_cast<int>(tex.mWidth), CV_8UC1, const_cast<aiTexel*>(tex.pcData));
    image = cv::imdecode(bytes, cv::IMREAD_COLOR);
  } else {
    const cv::Mat bgra(static_cast<int>(tex.mHeight), static_cast<int>(tex.mWidth), CV_8UC4,
                       const_cast<aiTexel*>(tex.pcData));
    cv::cvtColor(bgra, image, cv::COLOR_BGRA2BGR);
  }
  if (image.empty())
    throw Error(fileError(model_path, "embedded texture '" + std::string(tex.mFilename.C_Str()) +
                                          "' cannot be decoded (corrupt image)"));
  return image;
}

/// Resolves a texture reference from a material relative to the model's folder. Falls back to
/// the bare file name next to the model, because exporters often write absolute paths from
/// another machine.
fs::path resolveTexturePath(const std::string& ref, const fs::path& model_dir) {
  std::string clean = ref;
  std::replace(clean.begin(), clean.end(), '\\', '/');
  fs::path p(clean);
  if (p.is_relative()) p = model_dir / p;
  if (fs::exists(p)) return p;
  const fs::path local = model_dir / fs::path(clean).filename();
  return fs::exists(local) ? local : p;
}

/// Loads each distinct texture of the scene once; indices refer to `images`.
class TextureCache {
 public:
  TextureCache(const aiScene& scene, const std::string& model_path)
      : scene_(scene), model_path_(model_path), model_dir_(fs::path(model_path).parent_path()) {}

  /// Texture index of the material's diffuse/base-colour map, or -1 if it has none.
  int textureOf(const aiMaterial& mat, unsigned* uv_channel) {
    aiString ref;
    aiTextureType type = aiTextureType_DIFFUSE;
    if (mat.GetTexture(type, 0, &ref) != AI_SUCCESS) {
      type = aiTextureType_BASE_COLOR;
      if (mat.GetTexture(type, 0, &ref) != AI_SUCCESS) return -1;
    }
    int channel = 0;
    if (mat.Get(AI_MATKEY_UVWSRC(type, 0), channel) != AI_SUCCESS) channel = 0;
    *uv_channel = static_cast<unsigned>(std::max(channel, 0));
    const std::string key = ref.C_Str();
    if (key.empty()) return -1;
    auto it = index_.find(key);
    if (it != index_.end()) return it->second;
    images.push_back(load(key));
    index_[key] = static_cast<int>(images.size()) - 1;
    return index_[key];
  }

  std::vector<cv::Mat> images;

 private:
  cv::Mat load(const std::string& ref) {
    if (const aiTexture* tex = scene_.GetEmbeddedTexture(ref.c_str()))
      return decodeEmbedded(*tex, model_path_);
    if (!ref.empty() && ref[0] == '*')
      throw Error(fileError(model_path_, "embedded texture '" + ref + "' does not exist"));
    const fs::path file = resolveTexturePath(ref, model_dir_);
    if (!fs::exists(file))
      throw Error(fileError(model_path_, "texture file '" + file.string() + "' not found"));
    cv::Mat image = cv::imread(file.string(), cv::IMREAD_COLOR);
    if (image.empty())
      throw Error(fileError(model_path_, "texture file '" + file.string() +
                                             "' cannot be decoded (corrupt or unsupported image)"));
    return image;
  }

  const aiScene& scene_;
  std::string model_path_;
  fs::path model_dir_;
  std::map<std::string, int> index_;
};

/// Brings a triangle's UVs into [0,1]^2: shifts a tiled (repeating) triangle by whole periods
/// when it fits one period, otherwise clamps (an atlas cannot repeat a tile).
void normaliseUvs(std::array<Eigen::Vector2f, 3>& uv) {
  for (int axis = 0; axis < 2; ++axis) {
    float lo = std::min({uv[0][axis], uv[1][axis], uv[2][axis]});
    float hi = std::max({uv[0][axis], uv[1][axis], uv[2][axis]});
    const float shift = std::floor(lo);
    if (hi - shift <= 1.0f + 1e-5f) {
      for (auto& c : uv) c[axis] -= shift;
    }
    for (auto& c : uv) c[axis] = std::clamp(c[axis], 0.0f, 1.0f);
  }
}

/// Replaces per-source-texture UVs with atlas UVs and stores the atlas in the mesh.
void buildAtlas(MeshAssembler& as, const std::vector<cv::Mat>& images) {
  std::vector<cv::Rect> rects;
  as.mesh.texture = packTextureAtlas(images, rects);
  const float W = float(as.mesh.texture.cols), H = float(as.mesh.texture.rows);
  for (size_t t = 0; t < as.mesh.triangles.size(); ++t) {
    const int tex = as.triangle_texture[t];
    if (tex < 0) continue;
    auto& uv = as.mesh.triangle_uvs[t];
    normaliseUvs(uv);
    if (images.size() == 1) continue;
    const cv::Rect& r = rects[tex];
    for (auto& c : uv)
      c = Eigen::Vector2f((r.x + c.x() * r.width) / W, (r.y + c.y() * r.height) / H);
  }
}

// ------------------------------------------------------------------------------------------------
// Assimp scene -> Mesh.
// ------------------------------------------------------------------------------------------------

/// Walks the node tree and adds every referenced mesh with its accumulated node transform.
class SceneConverter {
 public:
  SceneConverter(const aiScene& scene, const std::string& path, double scale)
      : scene_(scene), textures_(scene, path), scale_(float(scale)) {}

  Mesh convert() {
    addNode(*scene_.mRootNode, aiMatrix4x4());
    buildAtlas(as_, textures_.images);
    return std::move(as_.mesh);
  }

 private:
  void addNode(const aiNode& node, const aiMatrix4x4& parent) {
    const aiMatrix4x4 global = parent * node.mTransformation;
    for (unsigned i = 0; i < node.mNumMeshes; ++i)
      addMesh(*scene_.mMeshes[node.mMeshes[i]], global);
    for (unsigned i = 0; i < node.mNumChildren; ++i) addNode(*node.mChildren[i], global);
  }

  void addMesh(const aiMesh& m, const aiMatrix4x4& transform) {
    unsigned channel = 0;
    int texture = -1;
    if (m.mMaterialIndex < scene_.mNumMaterials)
      texture = textures_.textureOf(*scene_.mMaterials[m.mMaterialIndex], &channel);
    const aiVector3D* uvsrc = (texture >= 0 && channel < AI_MAX_NUMBER_OF_TEXTURECOORDS)
                                  ? m.mTextureCoords[channel]
                                  : nullptr;
    if (!uvsrc) texture = -1;  // a texture without coordinates cannot be mapped
    const bool mirrored = transform.Determinant() < 0;  // mirroring flips the winding

    std::vector<uint32_t> ids(m.mNumVertices);
    for (unsigned v = 0; v < m.mNumVertices; ++v) {
      const aiVector3D p = transform * m.mVertices[v];
      ids[v] = as_.vertex(Eigen::Vector3f(p.x, p.y, p.z) * scale_);
    }
    auto uvOf = [&](unsigned v) {  // assimp UVs have v up; the Mesh uses image rows (v down)
      return uvsrc ? Eigen::Vector2f(uvsrc[v].x, 1.0f - uvsrc[v].y) : Eigen::Vector2f::Zero();
    };
    std::vector<SoupTriangle> soup;
    for (unsigned f = 0; f < m.mNumFaces; ++f) {
      const aiFace& face = m.mFaces[f];
      if (face.mNumIndices < 3) continue;  // points and lines are not surfaces
      std::vector<uint32_t> poly;
      std::vector<Eigen::Vector2f> uvs;
      for (unsigned c = 0; c < face.mNumIndices; ++c) {
        poly.push_back(ids[face.mIndices[c]]);
        uvs.push_back(uvOf(face.mIndices[c]));
      }
      if (mirrored) {  // keep corners and their UVs aligned
        std::reverse(poly.begin(), poly.end());
        std::reverse(uvs.begin(), uvs.end());
      }
      if (poly.size() == 3) {
        soup.push_back({{poly[0], poly[1], poly[2]}, {uvs[0], uvs[1], uvs[2]}});
      } else {
        as_.addPolygon(poly, texture >= 0 ? uvs : std::vector<Eigen::Vector2f>{}, texture);
      }
    }
    addMergedTriangles(as_, soup, texture);
  }

  const aiScene& scene_;
  TextureCache textures_;
  float scale_;
  MeshAssembler as_;
};

void checkReadableFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(fileError(path, "file not found"));
  if (!fs::is_regular_file(path, ec)) throw Error(fileError(path, "not a regular file"));
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw Error(fileError(path, "cannot open for reading"));
}

/// assimp silently drops a missing MTL file (the model would load untextured): report it.
void checkObjMaterialLibraries(const std::string& path) {
  std::ifstream in(path);
  const fs::path dir = fs::path(path).parent_path();
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("mtllib", 0) != 0) continue;
    std::string rest = line.substr(6);
    rest.erase(0, rest.find_first_not_of(" \t"));
    rest.erase(rest.find_last_not_of(" \t\r") + 1);
    if (rest.empty() || fs::exists(dir / rest)) continue;  // one name, possibly with spaces
    std::istringstream ss(rest);
    for (std::string name; ss >> name;) {  // or several names separated by blanks
      if (!fs::exists(dir / name))
        throw Error(fileError(path, "material library '" + (dir / name).string() + "' not found"));
    }
  }
}

std::string lowerExtension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext;
}

// ------------------------------------------------------------------------------------------------
// ViSP .cao (V1) reader.
// ------------------------------------------------------------------------------------------------

constexpr int kCaoSegments = 32;  ///< tessellation of .cao cylinders and circles

/// Polygon soup collected from a .cao file (and the files it load()s), in welded vertex ids.
struct CaoPolygons {
  MeshAssembler as;
  std::vector<std::vector<uint32_t>> polygons;
  /// Every cylinder end cap (centre, radius), so that circles describing it are not doubled.
  struct Cap {
    Eigen::Vector3f centre;
    float radius;
  };
  std::vector<Cap> caps;
};

/// Two unit vectors spanning the plane orthogonal to `axis`, with e1 x e2 = axis.
void planeBasis(const Eigen::Vector3f& axis, Eigen::Vector3f& e1, Eigen::Vector3f& e2) {
  e1 = axis.unitOrthogonal();
  e2 = axis.cross(e1);
}

/// Reads one .cao file line by line; comments (#...) and blank lines are skipped, trailing
/// attributes such as name=... are ignored.
class CaoReader {
 public:
  CaoReader(const std::string& path, float scale, CaoPolygons& out, int depth)
      : path_(path), scale_(scale), out_(out), depth_(depth), in_(path) {
    if (!in_) throw Error(fileError(path, "cannot open for reading"));
  }

  void read() {
    std::vector<std::string> tok;
    if (!next(tok) || tok[0].size() < 2 || tok[0][0] != 'V')
      fail("expected the version line 'V1' at the start");
    readIncludes();
    readPoints();
    readLines();
    readFacesFromLines();
    readFacesFromPoints();
    if (section("cylinders", /*optional=*/true)) readCylinders();
    if (section("circles", /*optional=*/true)) readCircles();
  }

 private:
  [[noreturn]] void fail(const std::string& problem) const {
    throw Error(fileError(path_, "line " + std::to_string(line_no_) + ": " + problem));
  }

  /// Next data line split into tokens; false at end of file.
  bool next(std::vector<std::string>& tok) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_no_;
      line = line.substr(0, line.find('#'));
      std::replace(line.begin(), line.end(), '\r', ' ');
      std::istringstream ss(line);
      tok.clear();
      for (std::string t; ss >> t;) tok.push_back(t);
      if (!tok.empty()) return true;
    }
    return false;
  }

  /// Numeric fields of a record; stops at the first non-numeric token (name=..., etc.).
  std::vector<double> numbers(const std::vector<std::string>& tok) const {
    std::vector<double> out;
    for (const auto& t : tok) {
      char* end = nullptr;
      const double v = std::strtod(t.c_str(), &end);
      if (end == t.c_str() || *end != '\0') break;
      if (!std::isfinite(v)) fail("non-finite number '" + t + "'");
      out.push_back(v);
    }
    return out;
  }

  /// A non-negative integer field (counts, indices); also rejects absurd sizes before casting.
  size_t integer(double v, const char* what) const {
    if (v < 0 || v != std::floor(v) || v > 1e9) fail(std::string("bad ") + what);
    return static_cast<size_t>(v);
  }

  std::vector<double> record(size_t at_least, const char* what) {
    std::vector<std::string> tok;
    if (!next(tok)) fail(std::string("unexpected end of file while reading ") + what);
    auto v = numbers(tok);
    if (v.size() < at_least) fail(std::string("malformed ") + what + " record");
    return v;
  }

  /// Reads a section's count line; `pending_` holds a count already read by readIncludes.
  bool section(const char* what, bool optional) {
    std::vector<std::string> tok;
    if (!pending_.empty()) {
      tok = pending_;
      pending_.clear();
    } else if (!next(tok)) {
      count_ = 0;
      if (optional) return false;  // old files may end before the cylinder/circle sections
      fail(std::string("unexpected end of file before the ") + what + " count");
    }
    const auto v = numbers(tok);
    if (v.empty()) fail(std::string("expected the ") + what + " count");
    count_ = integer(v[0], (std::string(what) + " count").c_str());
    return true;
  }

  /// load("file.cao") lines right after the version line: read those files into the same soup.
  void readIncludes() {
    std::vector<std::string> tok;
    while (next(tok)) {
      if (tok[0].rfind("load(", 0) != 0) {
        pending_ = tok;
        return;
      }
      std::string all;
      for (const auto& t : tok) all += t + " ";
      const size_t a = all.find('"'), b = all.find('"', a + 1);
      if (a == std::string::npos || b == std::string::npos) fail("malformed load(\"...\") line");
      fs::path inc = all.substr(a + 1, b - a - 1);
      if (inc.is_relative()) inc = fs::path(path_).parent_path() / inc;
      if (depth_ > 16) fail("load() nesting deeper than 16 (recursive includes?)");
      checkReadableFile(inc.string());
      CaoReader(inc.string(), scale_, out_, depth_ + 1).read();
    }
  }

  uint32_t point(double index) const {
    if (!(index >= 0) || index >= double(points_.size()) || index != std::floor(index))
      fail("point index " + std::to_string(static_cast<long long>(index)) + " out of range (" +
           std::to_string(points_.size()) + " points)");
    return points_[static_cast<size_t>(index)];
  }

  Eigen::Vector3f position(double index) const { return out_.as.mesh.vertices[point(index)]; }

  void readPoints() {
    section("points", false);
    for (size_t i = 0; i < count_; ++i) {
      const auto v = record(3, "point");
      points_.push_back(
          out_.as.vertex(Eigen::Vector3f(float(v[0]), float(v[1]), float(v[2])) * scale_));
    }
  }

  void readLines() {
    section("lines", false);
    for (size_t i = 0; i < count_; ++i) {
      const auto v = record(2, "line");
      lines_.push_back({point(v[0]), point(v[1])});
    }
  }

  /// A face from lines: chain the lines end to end into one closed vertex loop.
  void readFacesFromLines() {
    section("faces-from-lines", false);
    for (size_t i = 0; i < count_; ++i) {
      const auto v = record(1, "face-from-lines");
      const size_t n = integer(v[0], "corner count");
      if (n < 3 || v.size() < n + 1) fail("face from lines needs at least 3 line indices");
      std::vector<std::array<uint32_t, 2>> edges;
      for (size_t k = 1; k <= n; ++k) {
        const size_t line = integer(v[k], "line index");
        if (line >= lines_.size()) fail("line index " + std::to_string(line) + " out of range");
        edges.push_back(lines_[line]);
      }
      out_.polygons.push_back(chainLines(edges));
    }
  }

  std::vector<uint32_t> chainLines(std::vector<std::array<uint32_t, 2>> edges) const {
    std::vector<uint32_t> loop{edges[0][0], edges[0][1]};
    edges.erase(edges.begin());
    while (!edges.empty()) {
      auto it = std::find_if(edges.begin(), edges.end(), [&](const auto& e) {
        return e[0] == loop.back() || e[1] == loop.back();
      });
      if (it == edges.end()) fail("the lines of a face do not form a closed loop");
      loop.push_back((*it)[0] == loop.back() ? (*it)[1] : (*it)[0]);
      edges.erase(it);
    }
    if (loop.back() != loop.front()) fail("the lines of a face do not form a closed loop");
    loop.pop_back();
    return loop;
  }

  void readFacesFromPoints() {
    section("faces-from-points", false);
    for (size_t i = 0; i < count_; ++i) {
      const auto v = record(1, "face-from-points");
      const size_t n = integer(v[0], "corner count");
      if (n < 3 || v.size() < n + 1) fail("face from points needs at least 3 point indices");
      std::vector<uint32_t> poly;
      for (size_t k = 1; k <= n; ++k) poly.push_back(point(v[k]));
      out_.polygons.push_back(poly);
    }
  }

  /// Cylinder between two axis points: kCaoSegments side quads plus two end caps, so that the
  /// rendered object is solid (ViSP itself only tracks its silhouette).
  void readCylinders() {
    for (size_t i = 0; i < count_; ++i) {
      const auto v = record(3, "cylinder");
      const Eigen::Vector3f a = position(v[0]), b = position(v[1]);
      const float r = float(v[2]) * scale_;
      if (!(r > 0) || (b - a).norm() <= 0) fail("degenerate cylinder (zero radius or length)");
      Eigen::Vector3f e1, e2;
      planeBasis((b - a).normalized(), e1, e2);
      std::vector<uint32_t> ra, rb;  // rims around a and b, counter-clockwise about a->b
      for (int s = 0; s < kCaoSegments; ++s) {
        const float t = 2.0f * float(M_PI) * s / kCaoSegments;
        const Eigen::Vector3f d = r * (std::cos(t) * e1 + std::sin(t) * e2);
        ra.push_back(out_.as.vertex(a + d));
        rb.push_back(out_.as.vertex(b + d));
      }
      for (int s = 0; s < kCaoSegments; ++s) {
        const int s1 = (s + 1) % kCaoSegments;
        out_.polygons.push_back({ra[s], ra[s1], rb[s1], rb[s]});
      }
      out_.polygons.push_back(rb);  // cap at b faces along a->b
      out_.polygons.push_back(
          std::vector<uint32_t>(ra.rbegin(), ra.rend()));  // cap at a faces back
      out_.caps.push_back({a, r});
      out_.caps.push_back({b, r});
    }
  }

  /// Circle (radius, centre, two more points of its plane): a disc whose normal is
  /// (p1 - c) x (p2 - c). A circle that is the end of a cylinder is already its cap: skipped.
  void readCircles() {
    for (size_t i = 0; i < count_; ++i) {
      const auto v = record(4, "circle");
      const float r = float(v[0]) * scale_;
      const Eigen::Vector3f c = position(v[1]), p1 = position(v[2]), p2 = position(v[3]);
      const Eigen::Vector3f n = (p1 - c).cross(p2 - c);
      if (!(r > 0) || n.norm() <= 0) fail("degenerate circle (zero radius or collinear points)");
      const bool is_cap = std::any_of(out_.caps.begin(), out_.caps.end(), [&](const auto& cap) {
        return (cap.centre - c).norm() <= 1e-6f * r && std::abs(cap.radius - r) <= 1e-6f * r;
      });
      if (is_cap) continue;
      Eigen::Vector3f e1, e2;
      planeBasis(n.normalized(), e1, e2);
      std::vector<uint32_t> disc;
      for (int s = 0; s < kCaoSegments; ++s) {
        const float t = 2.0f * float(M_PI) * s / kCaoSegments;
        disc.push_back(out_.as.vertex(c + r * (std::cos(t) * e1 + std::sin(t) * e2)));
      }
      out_.polygons.push_back(disc);
    }
  }

  std::string path_;
  float scale_;
  CaoPolygons& out_;
  int depth_;
  std::ifstream in_;
  int line_no_ = 0;
  size_t count_ = 0;
  std::vector<std::string> pending_;
  std::vector<uint32_t> points_;
  std::vector<std::array<uint32_t, 2>> lines_;
};

/// Makes the polygons of each closed, edge-connected part consistently wound with outward
/// normals: neighbours must run through a shared edge in opposite directions, and the part's
/// signed volume must be positive. Open parts keep the file's order, which in ViSP's convention
/// is already counter-clockwise seen from the visible side.
void orientClosedParts(std::vector<std::vector<uint32_t>>& polys,
                       const std::vector<Eigen::Vector3f>& V) {
  std::unordered_map<uint64_t, std::vector<size_t>> by_edge;
  for (size_t p = 0; p < polys.size(); ++p)
    for (size_t k = 0; k < polys[p].size(); ++k)
      by_edge[edgeKey(polys[p][k], polys[p][(k + 1) % polys[p].size()])].push_back(p);
  auto runsForward = [](const std::vector<uint32_t>& poly, uint32_t a, uint32_t b) {
    for (size_t k = 0; k < poly.size(); ++k)
      if (poly[k] == a && poly[(k + 1) % poly.size()] == b) return true;
    return false;
  };
  std::vector<int> part(polys.size(), -1);
  std::vector<bool> flip(polys.size(), false);
  for (size_t seed = 0; seed < polys.size(); ++seed) {
    if (part[seed] >= 0) continue;
    std::vector<size_t> members{seed}, stack{seed};
    part[seed] = int(seed);
    bool closed = true;
    while (!stack.empty()) {  // breadth of one part, recording the flips it needs
      const size_t p = stack.back();
      stack.pop_back();
      for (size_t k = 0; k < polys[p].size(); ++k) {
        const uint32_t a = polys[p][k], b = polys[p][(k + 1) % polys[p].size()];
        const auto& users = by_edge[edgeKey(a, b)];
        if (users.size() != 2) closed = false;
        for (size_t q : users) {
          if (q == p || part[q] >= 0) continue;
          // Same direction in both (after p's own flip) means q is wound the other way.
          flip[q] = runsForward(polys[q], a, b) != flip[p];
          part[q] = int(seed);
          members.push_back(q);
          stack.push_back(q);
        }
      }
    }
    if (!closed) continue;
    double volume = 0;
    for (size_t p : members) {
      if (flip[p]) std::reverse(polys[p].begin(), polys[p].end());
      for (size_t k = 1; k + 1 < polys[p].size(); ++k)
        volume += double(V[polys[p][0]].dot(V[polys[p][k]].cross(V[polys[p][k + 1]])));
    }
    if (volume < 0)
      for (size_t p : members) std::reverse(polys[p].begin(), polys[p].end());
  }
}

// ------------------------------------------------------------------------------------------------
// OBJ writer helpers.
// ------------------------------------------------------------------------------------------------

void writeOrThrow(bool ok, const std::string& path) {
  if (!ok) throw Error(fileError(path, "cannot write file"));
}

}  // namespace

// Packs images into one atlas with simple shelf packing (tallest first). Each image gets a
// replicated border so bilinear sampling near a tile edge does not bleed in a neighbour.
// A single image is used as is, so UVs of single-texture models stay exactly as in the file.
cv::Mat packTextureAtlas(const std::vector<cv::Mat>& images, std::vector<cv::Rect>& rects) {
  rects.assign(images.size(), cv::Rect());
  if (images.empty()) return cv::Mat();
  if (images.size() == 1) {
    rects[0] = cv::Rect(0, 0, images[0].cols, images[0].rows);
    return images[0].clone();
  }
  const int pad = 2;
  std::vector<size_t> order(images.size());
  double area = 0;
  int width = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    order[i] = i;
    area += double(images[i].cols + 2 * pad) * (images[i].rows + 2 * pad);
    width = std::max(width, images[i].cols + 2 * pad);
  }
  width = std::max(width, static_cast<int>(std::ceil(std::sqrt(area))));
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return images[a].rows > images[b].rows; });
  std::vector<cv::Rect> padded(images.size());
  int x = 0, y = 0, shelf_h = 0;
  for (size_t i : order) {
    const int w = images[i].cols + 2 * pad, h = images[i].rows + 2 * pad;
    if (x + w > width) {  // shelf full: open the next one below
      x = 0;
      y += shelf_h;
      shelf_h = 0;
    }
    padded[i] = cv::Rect(x, y, w, h);
    x += w;
    shelf_h = std::max(shelf_h, h);
  }
  cv::Mat atlas(y + shelf_h, width, CV_8UC3, cv::Scalar(128, 128, 128));
  for (size_t i = 0; i < images.size(); ++i) {
    cv::Mat tile;
    cv::copyMakeBorder(images[i], tile, pad, pad, pad, pad, cv::BORDER_REPLICATE);
    tile.copyTo(atlas(padded[i]));
    rects[i] = cv::Rect(padded[i].x + pad, padded[i].y + pad, images[i].cols, images[i].rows);
  }
  return atlas;
}

// ================================================================================================
// Public API.
// ================================================================================================

Mesh loadCao(const std::string& path, double scale) {
  checkReadableFile(path);
  CaoPolygons cao;
  CaoReader(path, float(scale), cao, 0).read();
  orientClosedParts(cao.polygons, cao.as.mesh.vertices);
  for (const auto& poly : cao.polygons) cao.as.addPolygon(poly, {}, -1);
  if (cao.as.mesh.triangles.empty()) throw Error(fileError(path, "model has no faces"));
  cao.as.mesh.name = fs::path(path).stem().string();
  return std::move(cao.as.mesh);
}

Mesh loadMesh(const std::string& path, const MeshLoadOptions& options) {
  checkReadableFile(path);
  const std::string ext = lowerExtension(path);
  if (ext == ".cao") return loadCao(path, options.scale);
  if (ext == ".obj") checkObjMaterialLibraries(path);
  Assimp::Importer importer;
  // No aiProcess_Triangulate: polygons stay whole so that each becomes one face id.
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(path, aiProcess_ValidateDataStructure);
  } catch (const std::exception& e) {
    throw Error(fileError(path, std::string("cannot read model: ") + oneLine(e.what())));
  }
  if (!scene)
    throw Error(fileError(path, "cannot read model: " + oneLine(importer.GetErrorString())));
  if ((scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) || !scene->mRootNode)
    throw Error(fileError(path, "model is incomplete (no meshes)"));
  Mesh mesh = SceneConverter(*scene, path, options.scale).convert();
  if (mesh.triangles.empty()) throw Error(fileError(path, "model has no triangles"));
  mesh.name = fs::path(path).stem().string();
  return mesh;
}

/// Writes triangles (polygons are not reconstructed; loadMesh merges coplanar neighbours back
/// into faces). Textured faces use material "textured" with the PNG, others "plain" without UVs.
void saveMeshObj(const Mesh& mesh, const std::string& path) {
  const fs::path obj(path);
  const std::string stem = obj.stem().string();
  const fs::path dir = obj.parent_path();
  const fs::path mtl = dir / (stem + ".mtl");
  const std::string png = stem + ".png";
  const bool has_texture = !mesh.texture.empty();
  if (has_texture) {
    cv::Mat bgr = mesh.texture;
    if (bgr.type() != CV_8UC3) throw Error(fileError(path, "texture is not 8-bit BGR"));
    // Maximum zlib effort: slower to write, but bundled models stay small.
    const std::vector<int> params{cv::IMWRITE_PNG_COMPRESSION, 9};
    writeOrThrow(cv::imwrite((dir / png).string(), bgr, params), (dir / png).string());
  }
  {
    std::ofstream m(mtl);
    writeOrThrow(bool(m), mtl.string());
    m << "# written by blort\nnewmtl plain\nKd 0.8 0.8 0.8\n";
    if (has_texture) m << "\nnewmtl textured\nKd 1 1 1\nmap_Kd " << png << "\n";
    writeOrThrow(bool(m), mtl.string());
  }
  std::ofstream o(obj);
  writeOrThrow(bool(o), path);
  char buf[128];
  o << "# written by blort: " << mesh.vertices.size() << " vertices, " << mesh.triangles.size()
    << " triangles, " << mesh.faceCount() << " faces; metres\nmtllib " << stem << ".mtl\n";
  for (const auto& v : mesh.vertices) {
    std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g\n", v.x(), v.y(), v.z());
    o << buf;
  }
  auto textured = [&](size_t t) {
    return has_texture && mesh.triangle_face[t] < mesh.face_textured.size() &&
           mesh.face_textured[mesh.triangle_face[t]];
  };
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (!textured(t)) continue;
    for (const auto& uv : mesh.triangle_uvs[t]) {  // OBJ UVs have v up
      std::snprintf(buf, sizeof buf, "vt %.9g %.9g\n", uv.x(), 1.0 - double(uv.y()));
      o << buf;
    }
  }
  size_t textured_count = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) textured_count += textured(t);
  for (int pass = 0; pass < 2; ++pass) {  // pass 0: plain faces, pass 1: textured faces
    const size_t count = pass ? textured_count : mesh.triangles.size() - textured_count;
    if (count == 0) continue;
    o << "usemtl " << (pass ? "textured" : "plain") << "\n";
    size_t vt = 0;
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      const bool tex = textured(t);
      if (tex != bool(pass)) {
        vt += tex ? 3 : 0;
        continue;
      }
      const auto& tri = mesh.triangles[t];
      o << "f";
      for (int c = 0; c < 3; ++c) {
        o << ' ' << tri[c] + 1;
        if (tex) o << '/' << ++vt;
      }
      o << "\n";
    }
  }
  writeOrThrow(bool(o), path);
}

}  // namespace blort
