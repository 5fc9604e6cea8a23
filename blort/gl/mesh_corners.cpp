#include "blort/gl/mesh_corners.h"

#include <algorithm>
#include <cmath>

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

Texture uploadMeshTexture(const Api& gl, const cv::Mat& bgr) {
  Texture texture(gl);
  const int levels = 1 + static_cast<int>(std::floor(std::log2(std::max(bgr.cols, bgr.rows))));
  gl.BindTexture(GL_TEXTURE_2D, texture.id());
  gl.TexStorage2D(GL_TEXTURE_2D, levels, GL_RGBA8, bgr.cols, bgr.rows);
  gl.PixelStorei(GL_UNPACK_ALIGNMENT, 1);
  gl.PixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  gl.TexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, bgr.cols, bgr.rows, GL_BGR, GL_UNSIGNED_BYTE, bgr.data);
  gl.GenerateMipmap(GL_TEXTURE_2D);
  gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
  gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  gl.BindTexture(GL_TEXTURE_2D, 0);
  return texture;
}

}  // namespace blort::gl
