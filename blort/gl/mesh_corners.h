#pragma once
// Vertex layout shared by every GL pass that draws a Mesh (renderer, likelihood atlas).
#include <cstdint>
#include <vector>

#include "blort/core/mesh.h"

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

}  // namespace blort::gl
