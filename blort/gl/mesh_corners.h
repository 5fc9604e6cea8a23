#pragma once
// Vertex layout shared by every GL pass that draws a Mesh (renderer, likelihood atlas).
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "blort/core/mesh.h"
#include "blort/gl/program.h"

namespace blort::gl {

/// One triangle corner as uploaded (non-indexed: uv, face id and normal differ per triangle).
struct Corner {
  float position[3];
  float uv[2];
  int32_t face;
  float normal[3];
};

/// The mesh as a flat corner array, three corners per triangle.
std::vector<Corner> buildCorners(const Mesh& mesh);

/// Slots of a per-face flag buffer: face ids index it in the shaders.
size_t faceSlots(const Mesh& mesh);

/// Uploads a continuous CV_8UC3 BGR image as an immutable, mipmapped, linearly filtered,
/// edge-clamped RGBA8 texture (image row 0 = texture row t = 0, the mesh's v-down uvs). Every
/// pass that samples the mesh texture uses it, so all of them see the same colours.
Texture uploadMeshTexture(const Api& gl, const cv::Mat& bgr);

}  // namespace blort::gl
