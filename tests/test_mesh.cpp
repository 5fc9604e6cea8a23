// Tests for mesh primitives, loaders (OBJ, PLY, glTF/GLB, .cao), OBJ export and crease edges.
#include <assimp/material.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <assimp/Exporter.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "blort/core/error.h"
#include "blort/core/mesh.h"

namespace fs = std::filesystem;
using blort::creaseEdges;
using blort::makeBox;
using blort::makeCylinder;
using blort::Mesh;
using Eigen::Vector2f;
using Eigen::Vector3f;

namespace {

const std::string kVispMbt = "/usr/share/visp-images-data/ViSP-images/";

/// A fresh, empty directory per test under the system temp dir, removed afterwards.
struct TempDir {
  fs::path path;
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path = fs::temp_directory_path() /
           ("blort_test_mesh_" + std::string(info->test_suite_name()) + "_" + info->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

Vector3f normalOf(const Mesh& m, size_t t) {
  const auto& tri = m.triangles[t];
  return (m.vertices[tri[1]] - m.vertices[tri[0]]).cross(m.vertices[tri[2]] - m.vertices[tri[0]]);
}

Vector3f extentsOf(const Mesh& m) {
  Vector3f lo = m.vertices[0], hi = m.vertices[0];
  for (const auto& v : m.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  return hi - lo;
}

/// Signed volume (positive for a closed mesh with outward normals).
double signedVolume(const Mesh& m) {
  double vol = 0;
  for (const auto& t : m.triangles)
    vol += double(m.vertices[t[0]].dot(m.vertices[t[1]].cross(m.vertices[t[2]]))) / 6.0;
  return vol;
}

/// Closed and consistently oriented: every directed edge (by position) appears once and its
/// reverse once.
bool closedAndConsistent(const Mesh& m) {
  std::map<std::pair<std::array<float, 3>, std::array<float, 3>>, int> directed;
  auto key = [&](uint32_t i) {
    return std::array<float, 3>{m.vertices[i].x(), m.vertices[i].y(), m.vertices[i].z()};
  };
  for (const auto& t : m.triangles)
    for (int c = 0; c < 3; ++c) ++directed[{key(t[c]), key(t[(c + 1) % 3])}];
  for (const auto& [e, n] : directed) {
    auto rev = directed.find({e.second, e.first});
    if (n != 1 || rev == directed.end() || rev->second != 1) return false;
  }
  return true;
}

/// Every triangle's normal points away from the given interior point (convex shapes).
void expectOutward(const Mesh& m, const Vector3f& inside) {
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Vector3f c = (m.vertices[m.triangles[t][0]] + m.vertices[m.triangles[t][1]] +
                        m.vertices[m.triangles[t][2]]) /
                       3.f;
    EXPECT_GT(normalOf(m, t).dot(c - inside), 0.f) << "triangle " << t;
  }
}

/// True when corner c of triangle t of a matches corner d of triangle u of b (position, uv).
bool sameCorner(const Mesh& a, size_t t, int c, const Mesh& b, size_t u, int d, bool with_uv) {
  if ((a.vertices[a.triangles[t][c]] - b.vertices[b.triangles[u][d]]).norm() > 1e-6f) return false;
  return !with_uv || (a.triangle_uvs[t][c] - b.triangle_uvs[u][d]).norm() < 1e-5f;
}

/// Same geometry and mapping, whatever the vertex/triangle order: every triangle of `a` has a
/// distinct triangle in `b` with the same corners in the same cyclic order (same winding).
void expectSameGeometry(const Mesh& a, const Mesh& b, bool with_uv) {
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  EXPECT_EQ(a.vertices.size(), b.vertices.size());
  EXPECT_EQ(a.faceCount(), b.faceCount());
  std::vector<bool> used(b.triangles.size(), false);
  for (size_t t = 0; t < a.triangles.size(); ++t) {
    bool found = false;
    for (size_t u = 0; u < b.triangles.size() && !found; ++u) {
      for (int r = 0; r < 3 && !found && !used[u]; ++r) {
        found = sameCorner(a, t, 0, b, u, r, with_uv) &&
                sameCorner(a, t, 1, b, u, (r + 1) % 3, with_uv) &&
                sameCorner(a, t, 2, b, u, (r + 2) % 3, with_uv);
        if (found) used[u] = true;
      }
    }
    EXPECT_TRUE(found) << "triangle " << t << " has no match";
  }
}

/// A rich, non-repeating test texture (random blobs + text) so mapping errors show.
cv::Mat testTexture(int w, int h, unsigned seed = 7) {
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(240, 240, 240));
  std::mt19937 rng(seed);
  for (int i = 0; i < 60; ++i) {
    cv::circle(img, {int(rng() % w), int(rng() % h)}, 3 + int(rng() % 20),
               cv::Scalar(rng() % 256, rng() % 256, rng() % 256), cv::FILLED);
  }
  cv::putText(img, "blort", {w / 8, h / 2}, cv::FONT_HERSHEY_SIMPLEX, 1.5, {0, 0, 0}, 3);
  return img;
}

cv::Vec3b sampleAt(const Mesh& m, const Vector2f& uv) {
  const int x = std::clamp(int(uv.x() * m.texture.cols), 0, m.texture.cols - 1);
  const int y = std::clamp(int(uv.y() * m.texture.rows), 0, m.texture.rows - 1);
  return m.texture.at<cv::Vec3b>(y, x);
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const blort::Error& e) {
    return e.what();
  }
  return "<no blort::Error thrown>";
}

// ---- building assimp scenes for the exporter (glTF, PLY test files) ----

/// Converts a mesh to an assimp scene: corner-unique vertices with GL-convention UVs (v up).
/// With `quads`, consecutive triangle pairs (t0: a b c, t1: a c d) of one face become one quad.
aiScene* toAiScene(const Mesh& m, const std::string& texture_ref, bool quads,
                   const cv::Mat* embedded_png = nullptr) {
  auto* scene = new aiScene();
  scene->mRootNode = new aiNode();
  scene->mRootNode->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned[1]{0};
  scene->mNumMeshes = 1;
  scene->mMeshes = new aiMesh*[1];
  auto* mesh = scene->mMeshes[0] = new aiMesh();
  mesh->mMaterialIndex = 0;
  const unsigned n = unsigned(m.triangles.size() * 3);
  mesh->mNumVertices = n;
  mesh->mVertices = new aiVector3D[n];
  mesh->mTextureCoords[0] = new aiVector3D[n];
  mesh->mNumUVComponents[0] = 2;
  for (size_t t = 0; t < m.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) {
      const Vector3f& p = m.vertices[m.triangles[t][c]];
      mesh->mVertices[3 * t + c] = aiVector3D(p.x(), p.y(), p.z());
      const Vector2f& uv = m.triangle_uvs[t][c];
      mesh->mTextureCoords[0][3 * t + c] = aiVector3D(uv.x(), 1.f - uv.y(), 0.f);
    }
  std::vector<std::vector<unsigned>> faces;
  for (unsigned t = 0; t < m.triangles.size(); ++t) {
    if (quads) {
      faces.push_back({3 * t, 3 * t + 1, 3 * t + 2, 3 * t + 5});
      ++t;
    } else {
      faces.push_back({3 * t, 3 * t + 1, 3 * t + 2});
    }
  }
  mesh->mPrimitiveTypes = quads ? aiPrimitiveType_POLYGON : aiPrimitiveType_TRIANGLE;
  mesh->mNumFaces = unsigned(faces.size());
  mesh->mFaces = new aiFace[faces.size()];
  for (size_t f = 0; f < faces.size(); ++f) {
    mesh->mFaces[f].mNumIndices = unsigned(faces[f].size());
    mesh->mFaces[f].mIndices = new unsigned[faces[f].size()];
    std::copy(faces[f].begin(), faces[f].end(), mesh->mFaces[f].mIndices);
  }
  scene->mNumMaterials = 1;
  scene->mMaterials = new aiMaterial*[1];
  scene->mMaterials[0] = new aiMaterial();
  if (!texture_ref.empty()) {
    aiString ref(texture_ref);
    scene->mMaterials[0]->AddProperty(&ref, AI_MATKEY_TEXTURE_DIFFUSE(0));
  }
  if (embedded_png) {
    std::vector<uchar> bytes;
    cv::imencode(".png", *embedded_png, bytes);
    scene->mNumTextures = 1;
    scene->mTextures = new aiTexture*[1];
    auto* tex = scene->mTextures[0] = new aiTexture();
    tex->mWidth = unsigned(bytes.size());
    tex->mHeight = 0;
    std::strcpy(tex->achFormatHint, "png");
    tex->pcData = reinterpret_cast<aiTexel*>(new char[bytes.size()]);
    std::memcpy(tex->pcData, bytes.data(), bytes.size());
  }
  return scene;
}

void exportScene(aiScene* scene, const char* format, const fs::path& path) {
  Assimp::Exporter exporter;
  const aiReturn r = exporter.Export(scene, format, path.string());
  delete scene;
  ASSERT_EQ(r, aiReturn_SUCCESS) << exporter.GetErrorString();
}

const Vector3f kBoxSize(0.09f, 0.06f, 0.04f);

}  // namespace

// ------------------------------------------------------------------------------------------------
// Primitives
// ------------------------------------------------------------------------------------------------

TEST(MeshPrimitives, BoxCountsExtentsOutwardClosed) {
  const Mesh m = makeBox(kBoxSize);
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_EQ(m.triangles.size(), 12u);
  EXPECT_EQ(m.faceCount(), 6u);
  for (bool t : m.face_textured) EXPECT_FALSE(t);
  EXPECT_TRUE(m.texture.empty());
  EXPECT_TRUE(extentsOf(m).isApprox(kBoxSize, 1e-6f));
  EXPECT_TRUE(m.boundingCenter().isZero(1e-6f));
  expectOutward(m, Vector3f::Zero());
  EXPECT_TRUE(closedAndConsistent(m));
  EXPECT_NEAR(signedVolume(m), 0.09 * 0.06 * 0.04, 1e-9);
  m.validate();
  // Each face is two triangles with the same normal.
  for (size_t t = 0; t < 12; t += 2) {
    EXPECT_EQ(m.triangle_face[t], m.triangle_face[t + 1]);
    EXPECT_TRUE(m.triangleNormal(t).isApprox(m.triangleNormal(t + 1), 1e-6f));
  }
}

TEST(MeshPrimitives, BoxTextureAtlasCells) {
  const cv::Mat tex = testTexture(600, 400);
  const Mesh m = makeBox(kBoxSize, tex);
  ASSERT_EQ(m.faceCount(), 6u);
  for (bool t : m.face_textured) EXPECT_TRUE(t);
  EXPECT_EQ(m.texture.size(), tex.size());
  // Side order +X -X +Y / -Y +Z -Z in a 3x2 grid; every corner stays inside its cell.
  const Vector3f normals[6] = {Vector3f::UnitX(),  -Vector3f::UnitX(), Vector3f::UnitY(),
                               -Vector3f::UnitY(), Vector3f::UnitZ(),  -Vector3f::UnitZ()};
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const uint32_t f = m.triangle_face[t];
    EXPECT_TRUE(m.triangleNormal(t).isApprox(normals[f], 1e-6f)) << "face " << f;
    for (const auto& uv : m.triangle_uvs[t]) {
      EXPECT_GE(uv.x(), (f % 3) / 3.f);
      EXPECT_LE(uv.x(), (f % 3 + 1) / 3.f);
      EXPECT_GE(uv.y(), (f / 3) / 2.f);
      EXPECT_LE(uv.y(), (f / 3 + 1) / 2.f);
    }
  }
  // Vertical sides are upright: the top edge (v small) is at +z.
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    if (m.triangle_face[t] > 3) continue;
    for (int c = 0; c < 3; ++c) {
      const bool top = m.vertices[m.triangles[t][c]].z() > 0;
      const float v_local = std::fmod(m.triangle_uvs[t][c].y() * 2.f, 1.f);
      EXPECT_EQ(top, v_local < 0.5f);
    }
  }
  m.validate();
}

TEST(MeshPrimitives, CylinderCountsExtentsOutwardClosed) {
  const Mesh m = makeCylinder(0.035f, 0.10f, 32);
  EXPECT_EQ(m.faceCount(), 34u);
  EXPECT_EQ(m.triangles.size(), 32u * 4);
  EXPECT_EQ(m.vertices.size(), 66u);
  EXPECT_TRUE(extentsOf(m).isApprox(Vector3f(0.07f, 0.07f, 0.10f), 1e-5f));
  expectOutward(m, Vector3f::Zero());
  EXPECT_TRUE(closedAndConsistent(m));
  const double polygon_area = 0.5 * 32 * 0.035 * 0.035 * std::sin(2 * M_PI / 32);
  EXPECT_NEAR(signedVolume(m), polygon_area * 0.10, 1e-8);
  m.validate();
  EXPECT_THROW(makeCylinder(0.035f, 0.1f, 2), blort::Error);
  EXPECT_THROW(makeBox(Vector3f(0.1f, 0.f, 0.1f)), blort::Error);
}

TEST(MeshPrimitives, CylinderTextureLayout) {
  const Mesh m = makeCylinder(0.035f, 0.10f, 32, testTexture(512, 512));
  for (bool t : m.face_textured) EXPECT_TRUE(t);
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const uint32_t f = m.triangle_face[t];
    for (const auto& uv : m.triangle_uvs[t]) {
      EXPECT_TRUE(uv.x() >= 0 && uv.x() <= 1 && uv.y() >= 0 && uv.y() <= 1);
      if (f < 32) {
        EXPECT_LE(uv.y(), 0.5f);  // side band in the upper half
      } else if (f == 32) {
        EXPECT_TRUE(uv.x() <= 0.5f && uv.y() >= 0.5f);  // top cap
      } else {
        EXPECT_TRUE(uv.x() >= 0.5f && uv.y() >= 0.5f);  // bottom cap
      }
    }
  }
  // u increases with the angle: segment 0 spans u in [0, 1/32].
  EXPECT_NEAR(
      std::max({m.triangle_uvs[0][0].x(), m.triangle_uvs[0][1].x(), m.triangle_uvs[0][2].x()}),
      1.f / 32, 1e-6f);
}

// ------------------------------------------------------------------------------------------------
// Crease edges
// ------------------------------------------------------------------------------------------------

TEST(MeshPrimitives, AppendMeshRenumbersFacesAndMovesVertices) {
  const cv::Mat atlas = testTexture(96, 64);
  Mesh scene;
  Eigen::Isometry3f shift = Eigen::Isometry3f::Identity();
  shift.translation() = Vector3f(1, 0, 0);
  blort::appendMesh(scene, makeBox(Vector3f(0.1f, 0.1f, 0.1f), atlas));
  blort::appendMesh(scene, makeBox(Vector3f(0.1f, 0.1f, 0.1f), atlas), shift);
  EXPECT_NO_THROW(scene.validate());
  ASSERT_EQ(scene.faceCount(), 12u);
  EXPECT_EQ(scene.vertices.size(), 2 * makeBox(Vector3f(0.1f, 0.1f, 0.1f)).vertices.size());
  EXPECT_EQ(scene.triangle_face.back(), 11u);
  EXPECT_NEAR(scene.vertices.back().x() - scene.vertices[scene.vertices.size() / 2 - 1].x(), 1.0f,
              1e-6f);
  EXPECT_EQ(creaseEdges(scene, 1e-3).size(), 24u);
  // One mesh holds one atlas: a part with other texture pixels is refused.
  EXPECT_THROW(blort::appendMesh(scene, makeBox(Vector3f(0.1f, 0.1f, 0.1f), testTexture(64, 64))),
               blort::Error);
  EXPECT_THROW(blort::appendMesh(scene, makeBox(Vector3f(0.1f, 0.1f, 0.1f))), blort::Error);
}

TEST(MeshPrimitives, BlockSceneHasThePapersFaceCount) {
  const Mesh scene = blort::makeBlockScene(16, 0.16f, 3, testTexture(96, 64));
  EXPECT_NO_THROW(scene.validate());
  EXPECT_EQ(scene.faceCount(), 1536u);
  for (const Vector3f& v : scene.vertices) {
    EXPECT_LE(std::abs(v.x()), 0.08f + 1e-6f);
    EXPECT_LE(std::abs(v.y()), 0.08f + 1e-6f);
    EXPECT_GE(v.z(), -1e-6f);  // standing on z = 0
  }
  // Same seed, same scene; another seed, other heights.
  EXPECT_EQ(blort::makeBlockScene(16, 0.16f, 3).vertices,
            blort::makeBlockScene(16, 0.16f, 3).vertices);
  EXPECT_NE(blort::makeBlockScene(16, 0.16f, 4).vertices,
            blort::makeBlockScene(16, 0.16f, 3).vertices);
  EXPECT_THROW(blort::makeBlockScene(0, 0.16f, 3), blort::Error);
  EXPECT_THROW(blort::makeBlockScene(4, -1.0f, 3), blort::Error);
}

TEST(MeshPrimitives, MergedPartsKeepTheirOwnTexturesInOneAtlas) {
  std::vector<blort::MeshPart> parts;
  parts.push_back({makeBox(Vector3f(0.05f, 0.04f, 0.03f), testTexture(96, 64, 1)),
                   Eigen::Isometry3f(Eigen::Translation3f(0.1f, 0, 0))});
  parts.push_back({makeCylinder(0.02f, 0.05f, 12), Eigen::Isometry3f::Identity()});
  parts.push_back({makeCylinder(0.02f, 0.05f, 16, testTexture(128, 128, 2)),
                   Eigen::Isometry3f(Eigen::AngleAxisf(0.5f, Vector3f::UnitX()))});
  const Mesh merged = blort::mergeMeshes(parts, "merged");
  EXPECT_NO_THROW(merged.validate());
  ASSERT_EQ(merged.faceCount(), 6u + 14u + 18u);
  ASSERT_FALSE(merged.texture.empty());

  // Every textured triangle samples in the atlas what it sampled in its own texture (centroid,
  // bilinear); the untextured part stays untextured; vertices moved by their part's transform.
  size_t first_triangle = 0, first_vertex = 0;
  for (const blort::MeshPart& part : parts) {
    const Mesh& m = part.mesh;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      const size_t mt = first_triangle + t;
      EXPECT_EQ(merged.triangles[mt][0], m.triangles[t][0] + first_vertex);
      if (m.texture.empty()) {
        EXPECT_FALSE(merged.face_textured[merged.triangle_face[mt]]);
        continue;
      }
      auto centroidColour = [](const cv::Mat& tex, const std::array<Vector2f, 3>& uv) {
        const Vector2f c = (uv[0] + uv[1] + uv[2]) / 3.0f;
        cv::Mat patch;
        cv::getRectSubPix(tex, {1, 1}, {c.x() * tex.cols - 0.5f, c.y() * tex.rows - 0.5f}, patch);
        return cv::Vec3d(patch.at<cv::Vec3b>(0, 0));
      };
      const cv::Vec3d own = centroidColour(m.texture, m.triangle_uvs[t]);
      const cv::Vec3d atlas = centroidColour(merged.texture, merged.triangle_uvs[mt]);
      EXPECT_LE(cv::norm(own - atlas, cv::NORM_INF), 2.0) << "triangle " << mt;
    }
    for (size_t v = 0; v < m.vertices.size(); ++v)
      EXPECT_LE((merged.vertices[first_vertex + v] - part.into_T_part * m.vertices[v]).norm(),
                1e-6f);
    first_triangle += m.triangles.size();
    first_vertex += m.vertices.size();
  }
  Mesh broken = makeBox(Vector3f(0.05f, 0.04f, 0.03f));
  broken.triangles[0][0] = 999;
  EXPECT_THROW(blort::mergeMeshes({{broken, Eigen::Isometry3f::Identity()}}, "x"), blort::Error);
}

TEST(MeshEdges, BoxHasTwelveCreases) {
  const auto edges = creaseEdges(makeBox(kBoxSize), 30.0 * M_PI / 180);
  ASSERT_EQ(edges.size(), 12u);
  for (const auto& e : edges) {
    EXPECT_NEAR(e.normal_left.dot(e.normal_right), 0.f, 1e-6f);
    // The edge runs along one axis and lies on both adjacent sides.
    const Vector3f d = (e.b - e.a).cwiseAbs();
    EXPECT_EQ((d.array() > 1e-6f).count(), 1);
  }
}

TEST(MeshEdges, CylinderRimsOnlyAtThirtyDegrees) {
  const float h = 0.10f;
  const Mesh m = makeCylinder(0.035f, h, 32);
  const auto rims = creaseEdges(m, 30.0 * M_PI / 180);
  ASSERT_EQ(rims.size(), 64u);
  for (const auto& e : rims) {
    EXPECT_NEAR(std::abs(e.a.z()), h / 2, 1e-6f);
    EXPECT_NEAR(e.a.z(), e.b.z(), 1e-7f);
  }
  // 360/32 = 11.25 deg between side quads: at 5 deg the 32 vertical side edges appear too.
  const auto all = creaseEdges(m, 5.0 * M_PI / 180);
  EXPECT_EQ(all.size(), 96u);
}

TEST(MeshEdges, CurvedSurfaceFacetsAreTheCylinderSidesOnly) {
  const auto box = facesOnCurvedSurface(makeBox({0.1f, 0.06f, 0.04f}), 30.0 * M_PI / 180);
  ASSERT_EQ(box.size(), 6u);
  EXPECT_EQ(std::count(box.begin(), box.end(), true), 0);  // 90 deg folds
  const int S = 24;                                        // 15 deg folds between sides
  const auto cylinder = facesOnCurvedSurface(makeCylinder(0.03f, 0.1f, S), 30.0 * M_PI / 180);
  ASSERT_EQ(cylinder.size(), size_t(S + 2));
  for (int f = 0; f < S; ++f) EXPECT_TRUE(cylinder[f]) << f;
  EXPECT_FALSE(cylinder[S]);  // the caps meet the sides at 90 deg
  EXPECT_FALSE(cylinder[S + 1]);
  // An octagonal prism (45 deg folds) is a polyhedron at a 30 deg limit, curved at 50.
  const Mesh prism = makeCylinder(0.03f, 0.1f, 8);
  const auto at30 = facesOnCurvedSurface(prism, 30.0 * M_PI / 180);
  const auto at50 = facesOnCurvedSurface(prism, 50.0 * M_PI / 180);
  EXPECT_EQ(std::count(at30.begin(), at30.end(), true), 0);
  EXPECT_EQ(std::count(at50.begin(), at50.end(), true), 8);
  // A flat quad split into two faces (0 deg fold) is not curved.
  Mesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  flat.triangles = {{0, 1, 2}, {0, 2, 3}};
  flat.triangle_uvs.resize(2);
  flat.triangle_face = {0, 1};
  flat.face_textured = {false, false};
  const auto split = facesOnCurvedSurface(flat, 30.0 * M_PI / 180);
  EXPECT_FALSE(split[0]);
  EXPECT_FALSE(split[1]);
}

TEST(MeshEdges, BoundaryEdgesAndDuplicatedCorners) {
  // One quad made of two triangles with unshared (duplicated) corner vertices: 4 boundary edges,
  // the diagonal is inside the polygon.
  Mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}, {3, 4, 5}};
  m.triangle_uvs.resize(2);
  m.triangle_face = {0, 0};
  m.face_textured = {false};
  const auto edges = creaseEdges(m, 0.1);
  EXPECT_EQ(edges.size(), 4u);
  for (const auto& e : edges) EXPECT_TRUE(e.normal_left.isApprox(Vector3f::UnitZ()));
  // Same quad as two faces folded flat: the diagonal is no crease (0 deg) -> still 4.
  m.triangle_face = {0, 1};
  m.face_textured = {false, false};
  EXPECT_EQ(creaseEdges(m, 0.1).size(), 4u);
}

// ------------------------------------------------------------------------------------------------
// ViSP .cao
// ------------------------------------------------------------------------------------------------

TEST(MeshCao, VispCube) {
  const std::string path = kVispMbt + "mbt/cube.cao";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not installed";
  const Mesh m = blort::loadMesh(path);
  EXPECT_EQ(m.name, "cube");
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_EQ(m.triangles.size(), 12u);
  EXPECT_EQ(m.faceCount(), 6u);
  EXPECT_TRUE(extentsOf(m).isApprox(Vector3f::Constant(0.084f), 1e-6f));
  expectOutward(m, m.boundingCenter());
  EXPECT_TRUE(closedAndConsistent(m));
  EXPECT_NEAR(signedVolume(m), std::pow(0.084, 3), 1e-9);
  for (bool t : m.face_textured) EXPECT_FALSE(t);
  m.validate();
  // Scale (e.g. a model in other units).
  const Mesh mm = blort::loadCao(path, 1000.0);
  EXPECT_TRUE(extentsOf(mm).isApprox(Vector3f::Constant(84.f), 1e-4f));
  EXPECT_EQ(creaseEdges(m, 0.5).size(), 12u);
}

TEST(MeshCao, VispCubeAndCylinder) {
  const std::string path = kVispMbt + "mbt/cube_and_cylinder.cao";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not installed";
  const Mesh m = blort::loadCao(path);
  EXPECT_EQ(m.faceCount(), 6u + 32u + 2u);  // cube + tessellated cylinder with caps
  EXPECT_TRUE(closedAndConsistent(m));
  const double r = 0.04, polygon_area = 0.5 * 32 * r * r * std::sin(2 * M_PI / 32);
  EXPECT_NEAR(signedVolume(m), std::pow(0.084, 3) + polygon_area * 0.25, 1e-7);
  m.validate();
}

TEST(MeshCao, VispCylinderWithCircleCap) {
  const std::string path = kVispMbt + "mbt-cao/cylinder_cao_model_windows_line_ending.cao";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not installed";
  const Mesh m = blort::loadCao(path);
  EXPECT_EQ(m.faceCount(), 34u);  // the circle is the cylinder's cap: not doubled
  EXPECT_TRUE(closedAndConsistent(m));
  EXPECT_GT(signedVolume(m), 0);
}

TEST(MeshCao, FacesFromLinesIncludesAndOrientation) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  // Unit cube whose faces come from lines, with one face listed clockwise (inward): the loader
  // must still produce outward normals. Its top is in a load()ed file with a name attribute.
  writeText(dir / "top.cao",
            "V1\n4\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n0\n0\n1\n4 0 1 2 3 name=top\n0\n0\n");
  writeText(dir / "cube.cao",
            "V1\nload(\"top.cao\")\n# points\n8\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
            "0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
            "# lines\n12\n0 1\n1 2\n2 3\n3 0\n0 4\n1 5\n2 6\n3 7\n4 5\n5 6\n6 7\n7 4\n"
            "# faces from lines\n3\n4 0 1 2 3\n4 0 5 8 4\n4 1 6 9 5\n"
            "# faces from points\n2\n4 2 3 7 6\n4 3 0 4 7 # comment\n"
            "# cylinders\n0\n# circles\n0\n");
  const Mesh m = blort::loadMesh((dir / "cube.cao").string(), {0.5});
  EXPECT_EQ(m.faceCount(), 6u);
  EXPECT_EQ(m.triangles.size(), 12u);
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_TRUE(closedAndConsistent(m));
  EXPECT_NEAR(signedVolume(m), 0.125, 1e-7);
  expectOutward(m, Vector3f::Constant(0.25f));
}

TEST(MeshCao, ConcavePolygonIsEarClipped) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  // An L-shaped hexagon: a fan from corner 0 would cover the notch; ear clipping must not.
  writeText(dir / "l.cao",
            "V1\n6\n0 0 0\n2 0 0\n2 1 0\n1 1 0\n1 2 0\n0 2 0\n0\n0\n1\n6 0 1 2 3 4 5\n");
  const Mesh m = blort::loadCao((dir / "l.cao").string());
  ASSERT_EQ(m.triangles.size(), 4u);
  double area = 0;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Vector3f n = normalOf(m, t);
    EXPECT_GT(n.z(), 0.f);
    area += 0.5 * n.norm();
  }
  EXPECT_NEAR(area, 3.0, 1e-6);
}

TEST(MeshCao, ErrorsNameFileAndLine) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  writeText(dir / "bad_index.cao", "V1\n3\n0 0 0\n1 0 0\n0 1 0\n0\n0\n1\n3 0 1 7\n0\n0\n");
  const std::string msg = errorOf([&] { blort::loadCao((dir / "bad_index.cao").string()); });
  EXPECT_NE(msg.find("bad_index.cao"), std::string::npos) << msg;
  EXPECT_NE(msg.find("line 9"), std::string::npos) << msg;
  EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
  writeText(dir / "truncated.cao", "V1\n3\n0 0 0\n1 0 0\n");
  EXPECT_NE(
      errorOf([&] { blort::loadCao((dir / "truncated.cao").string()); }).find("truncated.cao"),
      std::string::npos);
  writeText(dir / "noversion.cao", "3\n0 0 0\n");
  EXPECT_NE(errorOf([&] { blort::loadCao((dir / "noversion.cao").string()); }).find("V1"),
            std::string::npos);
}

// ------------------------------------------------------------------------------------------------
// OBJ save/load round trips
// ------------------------------------------------------------------------------------------------

TEST(MeshObj, TexturedBoxRoundTrip) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  const Mesh box = makeBox(kBoxSize, testTexture(600, 400));
  blort::saveMeshObj(box, (dir / "box.obj").string());
  EXPECT_TRUE(fs::exists(dir / "box.mtl"));
  EXPECT_TRUE(fs::exists(dir / "box.png"));
  const Mesh back = blort::loadMesh((dir / "box.obj").string());
  EXPECT_EQ(back.name, "box");
  expectSameGeometry(box, back, true);
  for (bool t : back.face_textured) EXPECT_TRUE(t);
  ASSERT_EQ(back.texture.size(), box.texture.size());
  EXPECT_EQ(cv::norm(back.texture, box.texture, cv::NORM_INF), 0.0);
  EXPECT_TRUE(closedAndConsistent(back));
  back.validate();
}

TEST(MeshObj, CylinderRoundTripAndScale) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  const Mesh cyl = makeCylinder(0.035f, 0.10f, 32, testTexture(512, 512));
  blort::saveMeshObj(cyl, (dir / "cyl.obj").string());
  const Mesh back = blort::loadMesh((dir / "cyl.obj").string());
  expectSameGeometry(cyl, back, true);
  EXPECT_EQ(creaseEdges(back, 30.0 * M_PI / 180).size(), 64u);
  const Mesh mm = blort::loadMesh((dir / "cyl.obj").string(), {1000.0});
  EXPECT_TRUE(extentsOf(mm).isApprox(Vector3f(70.f, 70.f, 100.f), 1e-3f));
}

TEST(MeshObj, MixedTexturedAndPlainFaces) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  Mesh box = makeBox(kBoxSize, testTexture(300, 200));
  box.face_textured[4] = box.face_textured[5] = false;  // top and bottom untextured
  blort::saveMeshObj(box, (dir / "mixed.obj").string());
  const Mesh back = blort::loadMesh((dir / "mixed.obj").string());
  expectSameGeometry(box, back, false);
  size_t textured_triangles = 0;
  for (size_t t = 0; t < back.triangles.size(); ++t) {
    const bool textured = back.face_textured[back.triangle_face[t]];
    textured_triangles += textured;
    EXPECT_EQ(textured, std::abs(back.triangleNormal(t).z()) < 0.5f);
  }
  EXPECT_EQ(textured_triangles, 8u);
}

TEST(MeshObj, HandWrittenQuadsKeepPolygonsAndPackTwoTextures) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  cv::imwrite((dir / "red.png").string(), cv::Mat(16, 32, CV_8UC3, cv::Scalar(0, 0, 255)));
  cv::imwrite((dir / "blue.bmp").string(), cv::Mat(40, 20, CV_8UC3, cv::Scalar(255, 0, 0)));
  writeText(dir / "two.mtl", "newmtl r\nmap_Kd red.png\nnewmtl b\nmap_Kd textures/../blue.bmp\n");
  // Two quads (the second in a mirrored node would need glTF; here plain) and one pentagon.
  writeText(dir / "two.obj",
            "mtllib two.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv 3 0.5 0\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
            "usemtl r\nf 1/1 2/2 3/3 4/4\nusemtl b\nf 2/1 5/2 6/3 3/4\nusemtl none\nf 5 7 6\n");
  fs::create_directories(dir / "textures");
  const Mesh m = blort::loadMesh((dir / "two.obj").string());
  EXPECT_EQ(m.faceCount(), 3u);
  EXPECT_EQ(m.triangles.size(), 5u);
  EXPECT_EQ(m.vertices.size(), 7u);
  ASSERT_FALSE(m.texture.empty());
  EXPECT_GE(m.texture.cols * m.texture.rows, 16 * 32 + 40 * 20);
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Vector3f c = (m.vertices[m.triangles[t][0]] + m.vertices[m.triangles[t][1]] +
                        m.vertices[m.triangles[t][2]]) /
                       3.f;
    const bool textured = m.face_textured[m.triangle_face[t]];
    EXPECT_EQ(textured, c.x() < 2.f);
    if (!textured) continue;
    // Every corner samples the colour of its own texture inside the atlas.
    const cv::Vec3b want = c.x() < 1.f ? cv::Vec3b(0, 0, 255) : cv::Vec3b(255, 0, 0);
    for (const auto& uv : m.triangle_uvs[t]) {
      const Vector2f inset =
          0.9f * uv +
          0.1f * (m.triangle_uvs[t][0] + m.triangle_uvs[t][1] + m.triangle_uvs[t][2]) / 3.f;
      EXPECT_EQ(sampleAt(m, inset), want);
    }
  }
}

// ------------------------------------------------------------------------------------------------
// PLY and glTF via assimp's exporter
// ------------------------------------------------------------------------------------------------

TEST(MeshPly, BinaryPolygonsAndAsciiWithUvs) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  const Mesh box = makeBox(kBoxSize);
  exportScene(toAiScene(box, "", /*quads=*/true), "plyb", dir / "box.ply");
  const Mesh back = blort::loadMesh((dir / "box.ply").string());
  expectSameGeometry(box, back, false);
  EXPECT_EQ(back.faceCount(), 6u);
  EXPECT_TRUE(closedAndConsistent(back));
  // Hand-written ASCII PLY with per-vertex UVs: no texture file, so untextured.
  writeText(dir / "quad.ply",
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nproperty float s\nproperty float t\nelement face 1\n"
            "property list uchar int vertex_indices\nend_header\n"
            "0 0 0 0 0\n1 0 0 1 0\n1 1 0 1 1\n0 1 0 0 1\n4 0 1 2 3\n");
  const Mesh quad = blort::loadMesh((dir / "quad.ply").string());
  EXPECT_EQ(quad.faceCount(), 1u);
  EXPECT_EQ(quad.triangles.size(), 2u);
  EXPECT_FALSE(quad.face_textured[0]);
  EXPECT_GT(quad.triangleNormal(0).z(), 0.99f);
  // The common "comment TextureFile" convention makes it textured (v flipped to image rows).
  cv::imwrite((dir / "quad.png").string(), testTexture(64, 64));
  std::string with_texture = "ply\nformat ascii 1.0\ncomment TextureFile quad.png\n";
  {
    std::ifstream in(dir / "quad.ply");
    std::string line;
    std::getline(in, line);  // "ply"
    std::getline(in, line);  // "format ..."
    with_texture += std::string(std::istreambuf_iterator<char>(in), {});
  }
  writeText(dir / "quad_tex.ply", with_texture);
  const Mesh textured = blort::loadMesh((dir / "quad_tex.ply").string());
  ASSERT_TRUE(textured.face_textured[0]);
  for (size_t t = 0; t < 2; ++t)
    for (int c = 0; c < 3; ++c) {
      const Vector3f& p = textured.vertices[textured.triangles[t][c]];
      EXPECT_TRUE(textured.triangle_uvs[t][c].isApprox(Vector2f(p.x(), 1.f - p.y())));
    }
}

TEST(MeshGltf, ExternalTextureRoundTrip) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  const Mesh box = makeBox(kBoxSize, testTexture(600, 400));
  cv::imwrite((dir / "tex.png").string(), box.texture);
  exportScene(toAiScene(box, "tex.png", false), "gltf2", dir / "box.gltf");
  const Mesh back = blort::loadMesh((dir / "box.gltf").string());
  expectSameGeometry(box, back, true);  // triangles merge back into 6 sides
  for (bool t : back.face_textured) EXPECT_TRUE(t);
  EXPECT_EQ(cv::norm(back.texture, box.texture, cv::NORM_INF), 0.0);
}

TEST(MeshGltf, EmbeddedTextureGlbWithNodeTransform) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  const Mesh box = makeBox(kBoxSize, testTexture(600, 400));
  aiScene* scene = toAiScene(box, "*0", false, &box.texture);
  scene->mRootNode->mTransformation =
      aiMatrix4x4(1, 0, 0, 0.5f, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1);
  exportScene(scene, "glb2", dir / "box.glb");
  fs::remove(dir / "tex.png");
  const Mesh back = blort::loadMesh((dir / "box.glb").string());
  EXPECT_EQ(back.faceCount(), 6u);
  EXPECT_TRUE(back.boundingCenter().isApprox(Vector3f(0.5f, 0, 0), 1e-5f));
  EXPECT_TRUE(extentsOf(back).isApprox(kBoxSize, 1e-5f));
  ASSERT_EQ(back.texture.size(), box.texture.size());
  EXPECT_EQ(cv::norm(back.texture, box.texture, cv::NORM_INF), 0.0);
  EXPECT_TRUE(closedAndConsistent(back));
}

TEST(MeshGltf, HandWrittenUvConventionAndTranslation) {
  // glTF's UV origin is the image's top-left, like the Mesh convention: UVs must come out as
  // written. Top image half red, bottom half blue; the image's top is at +y of the quad.
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  cv::Mat img(64, 64, CV_8UC3, cv::Scalar(255, 0, 0));
  img.rowRange(0, 32).setTo(cv::Scalar(0, 0, 255));
  cv::imwrite((dir / "quad.png").string(), img);
  const float pos[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const float uv[8] = {0, 1, 1, 1, 1, 0, 0, 0};
  const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  std::ofstream bin(dir / "quad.bin", std::ios::binary);
  bin.write(reinterpret_cast<const char*>(pos), sizeof pos);
  bin.write(reinterpret_cast<const char*>(uv), sizeof uv);
  bin.write(reinterpret_cast<const char*>(idx), sizeof idx);
  bin.close();
  writeText(dir / "quad.gltf", R"({
 "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
 "nodes": [{"mesh": 0, "translation": [0, 0, 1]}],
 "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2,
                             "material": 0}]}],
 "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
 "textures": [{"source": 0}], "images": [{"uri": "quad.png"}],
 "buffers": [{"uri": "quad.bin", "byteLength": 92}],
 "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                 {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                 {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
 "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                "min": [0, 0, 0], "max": [1, 1, 0]},
               {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
               {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}]
})");
  const Mesh m = blort::loadMesh((dir / "quad.gltf").string());
  ASSERT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.faceCount(), 1u);  // the two coplanar triangles are one polygon
  ASSERT_TRUE(m.face_textured[0]);
  for (size_t t = 0; t < 2; ++t) {
    EXPECT_GT(m.triangleNormal(t).z(), 0.99f);
    for (int c = 0; c < 3; ++c) {
      const Vector3f& p = m.vertices[m.triangles[t][c]];
      EXPECT_FLOAT_EQ(p.z(), 1.f);
      EXPECT_TRUE(m.triangle_uvs[t][c].isApprox(Vector2f(p.x(), 1.f - p.y()))) << p.transpose();
    }
  }
  EXPECT_EQ(sampleAt(m, Vector2f(0.5f, 0.1f)), cv::Vec3b(0, 0, 255));  // image top: red
}

// ------------------------------------------------------------------------------------------------
// Bad input
// ------------------------------------------------------------------------------------------------

TEST(MeshErrors, MissingAndGarbageFiles) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  const std::string missing = (dir / "nope.obj").string();
  std::string msg = errorOf([&] { blort::loadMesh(missing); });
  EXPECT_NE(msg.find("nope.obj"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
  std::mt19937 rng(3);
  std::string garbage(4096, '\0');
  for (auto& c : garbage) c = char(rng());
  for (const char* name : {"garbage.obj", "garbage.ply", "garbage.glb", "garbage.gltf",
                           "garbage.cao", "garbage.stl", "garbage.xyz"}) {
    writeText(dir / name, garbage);
    msg = errorOf([&] { blort::loadMesh((dir / name).string()); });
    EXPECT_NE(msg.find(name), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  writeText(dir / "empty.obj", "# nothing\n");
  msg = errorOf([&] { blort::loadMesh((dir / "empty.obj").string()); });
  EXPECT_NE(msg.find("empty.obj"), std::string::npos) << msg;
}

TEST(MeshErrors, MissingAndCorruptTexture) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  writeText(dir / "m.mtl", "newmtl t\nmap_Kd lost.png\n");
  writeText(dir / "m.obj",
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
            "usemtl t\nf 1/1 2/2 3/3\n");
  std::string msg = errorOf([&] { blort::loadMesh((dir / "m.obj").string()); });
  EXPECT_NE(msg.find("m.obj"), std::string::npos) << msg;
  EXPECT_NE(msg.find("lost.png"), std::string::npos) << msg;
  writeText(dir / "nomtl.obj", "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  msg = errorOf([&] { blort::loadMesh((dir / "nomtl.obj").string()); });
  EXPECT_NE(msg.find("nomtl.obj"), std::string::npos) << msg;
  EXPECT_NE(msg.find("gone.mtl"), std::string::npos) << msg;
  writeText(dir / "lost.png", "this is not a png");
  msg = errorOf([&] { blort::loadMesh((dir / "m.obj").string()); });
  EXPECT_NE(msg.find("lost.png"), std::string::npos) << msg;
  EXPECT_NE(msg.find("corrupt"), std::string::npos) << msg;
}

// ------------------------------------------------------------------------------------------------
// Bundled models
// ------------------------------------------------------------------------------------------------

TEST(MeshModels, BundledBoxAndCylinder) {
  const fs::path models = fs::path(BLORT_SOURCE_DIR) / "models";
  const Mesh box = blort::loadMesh((models / "box" / "box.obj").string());
  EXPECT_EQ(box.faceCount(), 6u);
  EXPECT_TRUE(extentsOf(box).isApprox(kBoxSize, 1e-5f));
  EXPECT_TRUE(box.boundingCenter().isZero(1e-6f));
  for (bool t : box.face_textured) EXPECT_TRUE(t);
  EXPECT_TRUE(closedAndConsistent(box));
  box.validate();
  const Mesh cyl = blort::loadMesh((models / "cylinder" / "cylinder.obj").string());
  EXPECT_EQ(cyl.faceCount(), 34u);
  EXPECT_TRUE(extentsOf(cyl).isApprox(Vector3f(0.07f, 0.07f, 0.10f), 1e-5f));
  for (bool t : cyl.face_textured) EXPECT_TRUE(t);
  EXPECT_TRUE(closedAndConsistent(cyl));
  cyl.validate();
}

TEST(MeshSymmetry, CylindersAndConesHaveTheirAxisBoxesNone) {
  // A cylinder turned and moved arbitrarily, and saved and reloaded (the OBJ round trip splits
  // vertices at the UV seam and the rims): its axis is found wherever it points.
  Eigen::Isometry3f pose = Eigen::Isometry3f::Identity();
  pose.linear() = Eigen::AngleAxisf(0.7f, Vector3f(1, 2, -0.5f).normalized()).toRotationMatrix();
  pose.translation() = Vector3f(0.02f, -0.01f, 0.05f);
  Mesh cyl = makeCylinder(0.035f, 0.10f, 24, testTexture(256, 256));
  for (Vector3f& v : cyl.vertices) v = pose * v;
  const TempDir tmp;
  blort::saveMeshObj(cyl, (tmp.path / "cyl.obj").string());
  for (const Mesh& m : {cyl, blort::loadMesh((tmp.path / "cyl.obj").string())}) {
    const auto axis = blort::rotationalSymmetryAxis(m);
    ASSERT_TRUE(axis.has_value());
    const Vector3f expected = pose.linear() * Vector3f::UnitZ();
    EXPECT_GT(std::abs(axis->direction.dot(expected)), 0.9999f);
    // The point lies on the axis: its offset from the cylinder's centre runs along the axis.
    const Vector3f offset = axis->point - pose.translation();
    EXPECT_LT((offset - offset.dot(expected) * expected).norm(), 1e-4f);
  }
  // A box has no such axis, not even a square one whose four corners share a radius, with its
  // vertices split per face; nor has a half pipe (its rings have a gap of 180 deg).
  EXPECT_FALSE(blort::rotationalSymmetryAxis(makeBox(Vector3f(0.05f, 0.05f, 0.08f))).has_value());
  EXPECT_FALSE(blort::rotationalSymmetryAxis(makeBox(kBoxSize, testTexture(300, 200))).has_value());
  Mesh half = makeCylinder(0.035f, 0.10f, 24);
  half.vertices.erase(std::remove_if(half.vertices.begin(), half.vertices.end(),
                                     [](const Vector3f& v) { return v.x() < -1e-4f; }),
                      half.vertices.end());
  EXPECT_FALSE(blort::rotationalSymmetryAxis(half).has_value());
  // Too coarse a tessellation to count as round (a hexagonal prism).
  EXPECT_FALSE(blort::rotationalSymmetryAxis(makeCylinder(0.035f, 0.10f, 6)).has_value());
}
