#include "blort/tracker/texture_capture.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "blort/core/error.h"

namespace blort {
namespace {}  // namespace

std::vector<double> faceViewCosines(const Mesh& mesh, const Isometry3d& camera_T_object) {
  std::vector<double> cosine(mesh.faceCount(), -1.0);
  std::vector<Eigen::Vector3d> normal_sum(mesh.faceCount(), Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> centre_sum(mesh.faceCount(), Eigen::Vector3d::Zero());
  std::vector<int> count(mesh.faceCount(), 0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t f = mesh.triangle_face[t];
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3f a = mesh.vertices[tri[0]], b = mesh.vertices[tri[1]],
                          c = mesh.vertices[tri[2]];
    const double area = 0.5 * (b - a).cross(c - a).norm();
    normal_sum[f] += area * mesh.triangleNormal(t).cast<double>();
    centre_sum[f] += area * ((a + b + c) / 3.0f).cast<double>();
    count[f] += 1;
  }
  for (size_t f = 0; f < mesh.faceCount(); ++f) {
    if (count[f] == 0 || normal_sum[f].norm() == 0) continue;
    const double area = normal_sum[f].norm();
    const Eigen::Vector3d n = camera_T_object.linear() * (normal_sum[f] / area);
    const Eigen::Vector3d centre = camera_T_object * (centre_sum[f] / std::max(area, 1e-12));
    cosine[f] = -n.dot(centre.normalized());
  }
  return cosine;
}

namespace {

cv::Vec3b sampleBilinear(const cv::Mat& image, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double ax = x - x0, ay = y - y0;
  const cv::Vec3b& a = image.at<cv::Vec3b>(y0, x0);
  const cv::Vec3b& b = image.at<cv::Vec3b>(y0, x0 + 1);
  const cv::Vec3b& c = image.at<cv::Vec3b>(y0 + 1, x0);
  const cv::Vec3b& d = image.at<cv::Vec3b>(y0 + 1, x0 + 1);
  cv::Vec3b out;
  for (int k = 0; k < 3; ++k)
    out[k] = cv::saturate_cast<uint8_t>((1 - ay) * ((1 - ax) * a[k] + ax * b[k]) +
                                        ay * ((1 - ax) * c[k] + ax * d[k]));
  return out;
}

struct Chart {
  Eigen::Vector3d origin, axis_u, axis_v;  // plane frame of the face (object frame)
  double min_u = 1e9, min_v = 1e9, max_u = -1e9, max_v = -1e9;
};

}  // namespace

void buildCaptureAtlas(Mesh& mesh, int atlas_size) {
  const size_t faces = mesh.faceCount();
  if (faces == 0) throw Error("model '" + mesh.name + "': no faces to texture");
  std::vector<Chart> charts(faces);
  std::vector<Eigen::Vector3d> normal(faces, Eigen::Vector3d::Zero());
  std::vector<bool> has_origin(faces, false);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t f = mesh.triangle_face[t];
    const auto& tri = mesh.triangles[t];
    normal[f] += (mesh.vertices[tri[1]] - mesh.vertices[tri[0]])
                     .cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]])
                     .cast<double>();
    if (!has_origin[f]) {
      charts[f].origin = mesh.vertices[tri[0]].cast<double>();
      has_origin[f] = true;
    }
  }
  for (size_t f = 0; f < faces; ++f) {
    Eigen::Vector3d n = normal[f].norm() > 0 ? normal[f].normalized() : Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d helper =
        std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    charts[f].axis_u = n.cross(helper).normalized();
    charts[f].axis_v = n.cross(charts[f].axis_u);
  }
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    Chart& c = charts[mesh.triangle_face[t]];
    for (uint32_t i : mesh.triangles[t]) {
      const Eigen::Vector3d d = mesh.vertices[i].cast<double>() - c.origin;
      const double u = d.dot(c.axis_u), v = d.dot(c.axis_v);
      c.min_u = std::min(c.min_u, u);
      c.max_u = std::max(c.max_u, u);
      c.min_v = std::min(c.min_v, v);
      c.max_v = std::max(c.max_v, v);
    }
  }
  // Shelf packing at one metric scale for all faces, found by shrinking until everything fits.
  const int padding = 2;
  std::vector<cv::Rect> rects(faces);
  double scale = atlas_size;  // texels per metre, start optimistic
  double total_area = 0;
  for (const Chart& c : charts) total_area += (c.max_u - c.min_u) * (c.max_v - c.min_v);
  if (total_area > 0) scale = 0.9 * atlas_size / std::sqrt(total_area);
  for (int attempt = 0; attempt < 60; ++attempt, scale *= 0.93) {
    int x = 0, y = 0, shelf = 0;
    bool fits = true;
    for (size_t f = 0; f < faces && fits; ++f) {
      const int w =
          std::max(2, static_cast<int>(std::ceil((charts[f].max_u - charts[f].min_u) * scale))) +
          2 * padding;
      const int h =
          std::max(2, static_cast<int>(std::ceil((charts[f].max_v - charts[f].min_v) * scale))) +
          2 * padding;
      if (x + w > atlas_size) {
        x = 0;
        y += shelf;
        shelf = 0;
      }
      if (w > atlas_size || y + h > atlas_size) fits = false;
      rects[f] = cv::Rect(x, y, w, h);
      x += w;
      shelf = std::max(shelf, h);
    }
    if (fits) break;
    if (attempt == 59) throw Error("model '" + mesh.name + "': cannot pack texture atlas");
  }
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t f = mesh.triangle_face[t];
    const Chart& c = charts[f];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d d = mesh.vertices[mesh.triangles[t][k]].cast<double>() - c.origin;
      const double tu = rects[f].x + padding + (d.dot(c.axis_u) - c.min_u) * scale;
      const double tv = rects[f].y + padding + (d.dot(c.axis_v) - c.min_v) * scale;
      mesh.triangle_uvs[t][k] =
          Eigen::Vector2f(static_cast<float>(tu / atlas_size), static_cast<float>(tv / atlas_size));
    }
  }
  mesh.texture = cv::Mat::zeros(atlas_size, atlas_size, CV_8UC3);
  mesh.face_textured.assign(faces, false);
}

int captureTexture(Mesh& mesh, CaptureState& state, const cv::Mat& frame, const cv::Mat& face_id,
                   const Camera& camera, const Isometry3d& camera_T_object, double max_angle_rad) {
  if (frame.type() != CV_8UC3) throw Error("texture capture needs an 8-bit BGR frame");
  if (face_id.size() != frame.size() || face_id.type() != CV_32S)
    throw Error("texture capture: face id image must match the frame");
  if (mesh.texture.empty())
    throw Error("model '" + mesh.name + "': no texture atlas to capture into");
  state.best_cosine.resize(mesh.faceCount(), 0.0);
  const std::vector<double> cosine = faceViewCosines(mesh, camera_T_object);
  const double min_cosine = std::cos(max_angle_rad);
  std::vector<bool> update(mesh.faceCount(), false);
  for (size_t f = 0; f < mesh.faceCount(); ++f)
    update[f] = cosine[f] >= min_cosine && cosine[f] > state.best_cosine[f] + 1e-3;

  const int W = mesh.texture.cols, H = mesh.texture.rows;
  std::vector<bool> touched(mesh.faceCount(), false);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint32_t f = mesh.triangle_face[t];
    if (!update[f]) continue;
    const auto& uv = mesh.triangle_uvs[t];
    Eigen::Vector2d p[3];
    Eigen::Vector3d X[3];
    for (int k = 0; k < 3; ++k) {
      p[k] = Eigen::Vector2d(uv[k].x() * W, uv[k].y() * H);
      X[k] = camera_T_object * mesh.vertices[mesh.triangles[t][k]].cast<double>();
    }
    const double area =
        (p[1] - p[0]).x() * (p[2] - p[0]).y() - (p[1] - p[0]).y() * (p[2] - p[0]).x();
    if (std::abs(area) < 1e-9) continue;
    const int x0 =
        std::max(0, static_cast<int>(std::floor(std::min({p[0].x(), p[1].x(), p[2].x()}))) - 1);
    const int x1 =
        std::min(W - 1, static_cast<int>(std::ceil(std::max({p[0].x(), p[1].x(), p[2].x()}))) + 1);
    const int y0 =
        std::max(0, static_cast<int>(std::floor(std::min({p[0].y(), p[1].y(), p[2].y()}))) - 1);
    const int y1 =
        std::min(H - 1, static_cast<int>(std::ceil(std::max({p[0].y(), p[1].y(), p[2].y()}))) + 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        // Barycentric coordinates of the texel centre; a small tolerance fills chart seams.
        const Eigen::Vector2d q(x + 0.5, y + 0.5);
        const double b1 =
            ((q - p[0]).x() * (p[2] - p[0]).y() - (q - p[0]).y() * (p[2] - p[0]).x()) / area;
        const double b2 =
            ((p[1] - p[0]).x() * (q - p[0]).y() - (p[1] - p[0]).y() * (q - p[0]).x()) / area;
        const double b0 = 1 - b1 - b2;
        const double tol = -1.5 / std::sqrt(std::abs(area));
        if (b0 < tol || b1 < tol || b2 < tol) continue;
        const Eigen::Vector3d Xc = b0 * X[0] + b1 * X[1] + b2 * X[2];
        if (Xc.z() <= 0) continue;
        const Eigen::Vector2d img = camera.project(Xc);
        const int u = static_cast<int>(std::lround(img.x())),
                  v = static_cast<int>(std::lround(img.y()));
        if (img.x() < 0 || img.y() < 0 || u >= frame.cols - 1 || v >= frame.rows - 1) continue;
        if (face_id.at<int>(v, u) != static_cast<int>(f)) continue;  // occluded or off the face
        mesh.texture.at<cv::Vec3b>(y, x) = sampleBilinear(frame, img.x(), img.y());
        touched[f] = true;
      }
  }
  int updated = 0;
  for (size_t f = 0; f < mesh.faceCount(); ++f)
    if (touched[f]) {
      state.best_cosine[f] = cosine[f];
      mesh.face_textured[f] = true;
      ++updated;
    }
  return updated;
}

bool hasUncapturedVisibleFace(const Mesh& mesh, const CaptureState& state, const Camera&,
                              const Isometry3d& camera_T_object, double max_angle_rad) {
  const std::vector<double> cosine = faceViewCosines(mesh, camera_T_object);
  const double min_cosine = std::cos(max_angle_rad);
  for (size_t f = 0; f < mesh.faceCount(); ++f) {
    const double best = f < state.best_cosine.size() ? state.best_cosine[f] : 0.0;
    if (cosine[f] >= min_cosine && best <= 0) return true;
  }
  return false;
}

}  // namespace blort
