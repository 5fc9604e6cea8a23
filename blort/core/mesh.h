#pragma once
// Triangle mesh with optional colour texture: the object model the tracker renders.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace blort {

/// A triangle mesh in object coordinates (metres), with per-corner texture coordinates and one
/// colour texture atlas. Triangles keep the id of the polygon ("face") they were triangulated
/// from, so per-face decisions (texture vs geometry edges, capture) work on whole polygons.
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;           ///< object frame, metres
  std::vector<std::array<uint32_t, 3>> triangles;  ///< indices into vertices, counter-clockwise
                                                   ///< seen from outside (outward normal)
  std::vector<std::array<Eigen::Vector2f, 3>> triangle_uvs;  ///< per corner, [0,1]^2, v down
                                                             ///< (OpenCV image rows)
  std::vector<uint32_t> triangle_face;                       ///< polygon (face) id of each triangle
  std::vector<bool> face_textured;  ///< per face: has meaningful texture in `texture`
  cv::Mat texture;                  ///< CV_8UC3 BGR atlas; empty when untextured
  std::string name;                 ///< file stem, for messages

  size_t faceCount() const { return face_textured.size(); }
  /// Outward unit normal of triangle t (object frame).
  Eigen::Vector3f triangleNormal(size_t t) const;
  /// Centre and radius of a bounding sphere (metres).
  Eigen::Vector3f boundingCenter() const;
  float boundingRadius() const;
  /// Throws blort::Error when indices are out of range, arrays disagree in size, or values are
  /// not finite.
  void validate() const;
};

/// A straight geometry edge between two mesh vertices (object frame) with the outward normals of
/// its two adjacent faces (equal for a boundary edge).
struct GeometryEdge {
  Eigen::Vector3f a, b;
  Eigen::Vector3f normal_left, normal_right;
  /// Distance from the edge's line to the third vertex of its left / right triangle (metres):
  /// how wide the adjacent face is across the edge, so a renderer can tell when that face is
  /// seen so obliquely that the edge nearly coincides with the face's other border.
  float width_left = 0, width_right = 0;
};

/// First intersection of a ray with the mesh (object frame).
struct RayHit {
  float distance = 0;   ///< along the unit ray direction (metres)
  size_t triangle = 0;  ///< index into mesh.triangles
  Eigen::Vector3f point = Eigen::Vector3f::Zero();
};

/// Nearest hit (distance > 0) of origin + t * direction (unit) with any triangle, either side.
std::optional<RayHit> intersectRay(const Mesh& mesh, const Eigen::Vector3f& origin,
                                   const Eigen::Vector3f& direction);

/// Options for loading models.
struct MeshLoadOptions {
  double scale = 1.0;  ///< multiplies vertex coordinates (e.g. 0.001 for models in mm)
};

/// Loads OBJ (+MTL, textures), PLY, glTF/GLB, ViSP .cao and other assimp formats into a Mesh.
/// All parts are merged into one mesh and all textures packed into one atlas. Each polygon of
/// the file is one face; triangles are grouped into one face with coplanar (0.1 deg) edge
/// neighbours of the same material, so triangulated sides stay whole. Throws
/// blort::Error naming the file and the problem on missing/corrupt input.
Mesh loadMesh(const std::string& path, const MeshLoadOptions& options = {});

/// Parses a ViSP .cao (V1) model: faces from points and from lines (polygons, ear-clipped),
/// cylinders (32 side quads + 2 caps) and circles (32-gon discs), load("...") includes.
/// Closed parts are oriented outward; open parts keep ViSP's order. Untextured.
Mesh loadCao(const std::string& path, double scale = 1.0);

/// Writes the mesh as OBJ + MTL + PNG texture (path ends in .obj).
void saveMeshObj(const Mesh& mesh, const std::string& path);

/// Edges where adjacent faces meet at more than crease_angle_rad, plus boundary edges.
/// Edges between triangles of the same polygon are never crease edges.
std::vector<GeometryEdge> creaseEdges(const Mesh& mesh, double crease_angle_rad);

/// Per face: true when it meets another face along an edge at a fold between 0.5 deg and
/// max_fold_rad, i.e. it is one facet of a tessellated curved surface (a cylinder's side), not
/// a side of a polyhedron (a box's faces meet at 90 deg).
std::vector<bool> facesOnCurvedSurface(const Mesh& mesh, double max_fold_rad);

/// An axis the shape is rotationally symmetric about (object frame): turning the mesh about it
/// leaves the geometry, though not the texture, unchanged.
struct SymmetryAxis {
  Eigen::Vector3f point;      ///< a point on the axis (metres)
  Eigen::Vector3f direction;  ///< unit direction
};

/// The mesh's axis of rotational symmetry if it has one (a cylinder, cone, can or bottle,
/// tessellated with at least 8 segments), found among the vertices' principal axes through their
/// centroid: the vertices must lie on rings about the axis, each ring (vertices at one height,
/// within tolerance_rel of the mesh's size) holding at least 8 vertices at one radius (within
/// tolerance_rel of the size) or lying on the axis. A box or any shape without such an axis gives
/// nullopt.
std::optional<SymmetryAxis> rotationalSymmetryAxis(const Mesh& mesh, double tolerance_rel = 0.01);

/// Procedural models used by demos, tests and benchmarks (object origin at the centre).
/// Box with the given extents (metres), one polygon per side; textured when texture is non-empty
/// (the texture is laid out as a 3x2 atlas of the six sides).
Mesh makeBox(const Eigen::Vector3f& extents, const cv::Mat& texture = cv::Mat());
/// Cylinder along z with `segments` side faces and two caps (one polygon each).
Mesh makeCylinder(float radius, float height, int segments, const cv::Mat& texture = cv::Mat());
/// Appends `part`, moved by into_T_part, to `into`: its faces get new ids after into's. Both must
/// share one texture atlas (the same pixels) or `into` must be empty; throws blort::Error
/// otherwise, since one mesh holds one atlas.
void appendMesh(Mesh& into, const Mesh& part,
                const Eigen::Isometry3f& into_T_part = Eigen::Isometry3f::Identity());
/// One part of a model assembled by mergeMeshes: a mesh (with its own texture or none) and where
/// it sits in the merged model's frame.
struct MeshPart {
  Mesh mesh;
  Eigen::Isometry3f into_T_part = Eigen::Isometry3f::Identity();
};
/// Merges parts with different textures into one rigid mesh: the textures are packed into one
/// atlas (packTextureAtlas) and each part's UVs remapped into its tile; faces keep their order,
/// part by part. Untextured parts stay untextured. Throws blort::Error when a part is invalid.
Mesh mergeMeshes(const std::vector<MeshPart>& parts, const std::string& name);
/// Packs 8-bit BGR images into one atlas (shelf packing, tallest first, 2 px replicated border
/// around each so bilinear sampling does not bleed); rects receives each image's place. A
/// single image is returned as is.
cv::Mat packTextureAtlas(const std::vector<cv::Mat>& images, std::vector<cv::Rect>& rects);
/// A table-top "block world" scene as one rigid model: a blocks_per_side^2 grid of boxes of
/// random heights (seeded) on a square footprint (metres), all textured with the same 3x2 box
/// atlas (may be empty). 6 faces per block: 256 blocks give the paper's 1536-face complex scene.
Mesh makeBlockScene(int blocks_per_side, float footprint_m, unsigned seed,
                    const cv::Mat& texture = cv::Mat());

}  // namespace blort
