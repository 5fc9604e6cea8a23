#include "blort/recognizer/mesh_geometry.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace blort {

cv::Mat projectSilhouette(const Mesh& mesh, const Camera& camera,
                          const Isometry3d& camera_T_object) {
  cv::Mat mask = cv::Mat::zeros(camera.height(), camera.width(), CV_8U);
  std::vector<Eigen::Vector3d> in_camera(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    in_camera[i] = camera_T_object * mesh.vertices[i].cast<double>();
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3d& a = in_camera[tri[0]];
    const Eigen::Vector3d& b = in_camera[tri[1]];
    const Eigen::Vector3d& c = in_camera[tri[2]];
    if (a.z() <= 1e-3 || b.z() <= 1e-3 || c.z() <= 1e-3) continue;
    // Back faces lie under front faces of a closed mesh; drawing both keeps open meshes whole.
    cv::Point poly[3];
    const Eigen::Vector3d* corners[3] = {&a, &b, &c};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d p = camera.project(*corners[k]);
      if (!p.allFinite() || std::abs(p.x()) > 1e5 || std::abs(p.y()) > 1e5) return mask;
      poly[k] = cv::Point(static_cast<int>(std::lround(p.x() * 16)),
                          static_cast<int>(std::lround(p.y() * 16)));
    }
    cv::fillConvexPoly(mask, poly, 3, cv::Scalar(255), cv::LINE_8, 4);
  }
  return mask;
}

}  // namespace blort
