#include "support/reference_likelihood.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "blort/core/error.h"

namespace blort::test {
namespace {

/// A mesh triangle in object coordinates (double precision for the ray casts).
struct Triangle {
  Eigen::Vector3d a, b, c, normal;
};

/// The NMS step direction of an orientation code (the 4 sectors of thinEdges).
cv::Point nmsStep(uint8_t code) {
  const double theta = code * M_PI / 256.0;
  const double gx = std::cos(theta), gy = std::sin(theta);
  const double ax = std::abs(gx), ay = std::abs(gy);
  if (ay <= 0.4142 * ax) return {1, 0};
  if (ax <= 0.4142 * ay) return {0, 1};
  if ((gx > 0) == (gy > 0)) return {1, 1};
  return {-1, 1};
}

/// Möller–Trumbore: ray parameter of the hit with triangle t, or nullopt.
std::optional<double> intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                const Triangle& t) {
  const Eigen::Vector3d e1 = t.b - t.a, e2 = t.c - t.a;
  const Eigen::Vector3d p = dir.cross(e2);
  const double det = e1.dot(p);
  if (std::abs(det) < 1e-15) return std::nullopt;
  const double inv = 1.0 / det;
  const Eigen::Vector3d s = origin - t.a;
  const double u = s.dot(p) * inv;
  if (u < 0 || u > 1) return std::nullopt;
  const Eigen::Vector3d q = s.cross(e1);
  const double v = dir.dot(q) * inv;
  if (v < 0 || u + v > 1) return std::nullopt;
  const double hit = e2.dot(q) * inv;
  if (hit <= 0) return std::nullopt;
  return hit;
}

}  // namespace

/// Mesh triangles and the attached edge texture of the current representative view.
struct ReferenceLikelihood::Object {
  const gl::MeshRenderer* renderer = nullptr;
  std::vector<Triangle> triangles;
  bool valid = false;
  double scale = 1;
  std::optional<Camera> working;
  Isometry3d representative = Isometry3d::Identity();
  cv::Rect roi;         // working pixels
  cv::Mat depth;        // CV_32F representative depth
  cv::Mat has_edge;     // CV_8U attached edge texel
  cv::Mat orientation;  // CV_8U code of the attached edge
  cv::Mat offset;       // CV_8SC2 (dx, dy) back to where the edge was detected
};

ReferenceLikelihood::ReferenceLikelihood(const Camera& camera, const EdgeParams& camera_edges,
                                         const EdgeParams& model_edges, Bias bias)
    : camera_(camera), camera_params_(camera_edges), model_params_(model_edges), bias_(bias) {
  setCoarseness(0.0);
}

void ReferenceLikelihood::setCoarseness(double coarseness) {
  const double t = std::clamp(coarseness, 0.0, 1.0);
  const EdgeParams& p = camera_params_;
  const bool coarse = p.coarse_spread_levels > 0;
  const double levels =
      coarse ? p.spread_levels + t * (p.coarse_spread_levels - p.spread_levels) : p.spread_levels;
  const double decay =
      coarse ? p.spread_decay + t * (p.coarse_spread_decay - p.spread_decay) : p.spread_decay;
  for (int code = 0; code < 256; ++code) {
    const double d = code / kDistanceUnitsPerPixel;
    strength_of_distance_[code] =
        code == 255 || d > levels + 0.5 ? 0.0f : static_cast<float>(std::pow(decay, d));
  }
}

ReferenceLikelihood::~ReferenceLikelihood() = default;

int ReferenceLikelihood::addObject(const gl::MeshRenderer& renderer) {
  auto obj = std::make_unique<Object>();
  obj->renderer = &renderer;
  const Mesh& mesh = renderer.mesh();
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    obj->triangles.push_back(
        {mesh.vertices[tri[0]].cast<double>(), mesh.vertices[tri[1]].cast<double>(),
         mesh.vertices[tri[2]].cast<double>(), mesh.triangleNormal(t).cast<double>()});
  }
  objects_.push_back(std::move(obj));
  return static_cast<int>(objects_.size()) - 1;
}

void ReferenceLikelihood::setFrame(const cv::Mat& grey, cv::Rect roi) {
  camera_edges_ = spreadEdges(thinEdges(grey, roi, camera_params_), camera_params_);
}

void ReferenceLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                            const gl::ShadingOptions& shading) {
  Object& obj = *objects_.at(object);
  obj.valid = false;
  const Mesh& mesh = obj.renderer->mesh();
  if (gl::MeshRenderer::projectedBounds(mesh, camera_, camera_T_object, 0).area() <= 0) return;
  obj.scale = scale_;
  obj.working = scale_ == 1.0 ? camera_ : camera_.scaled(scale_);
  obj.roi = gl::MeshRenderer::projectedBounds(mesh, *obj.working, camera_T_object, 4);
  if (obj.roi.width < 4 || obj.roi.height < 4) return;
  const gl::RenderedView view =
      obj.renderer->render(*obj.working, camera_T_object, shading, obj.roi);
  const cv::Mat grey = toGreyFloat(view.colour);
  const EdgeImage thin = thinEdges(grey, cv::Rect(0, 0, grey.cols, grey.rows), model_params_);
  obj.depth = view.depth;
  obj.representative = camera_T_object;

  const cv::Rect inside(0, 0, grey.cols, grey.rows);
  auto depth_at = [&](cv::Point p) { return inside.contains(p) ? view.depth.at<float>(p) : 0.f; };
  auto edge_at = [&](cv::Point p) { return inside.contains(p) && thin.strength.at<uint8_t>(p); };
  // Surface pixel a background edge pixel attaches to (itself when there is none).
  auto target = [&](cv::Point q) {
    const cv::Point step = nmsStep(thin.orientation.at<uint8_t>(q));
    const float d1 = depth_at(q - step), d2 = depth_at(q + step);
    if (d1 > 0 && (d2 <= 0 || d1 <= d2)) return q - step;
    if (d2 > 0) return q + step;
    return q;
  };
  obj.has_edge = cv::Mat::zeros(grey.size(), CV_8U);
  obj.orientation = cv::Mat::zeros(grey.size(), CV_8U);
  obj.offset = cv::Mat::zeros(grey.size(), CV_8SC2);
  for (int y = 0; y < grey.rows; ++y)
    for (int x = 0; x < grey.cols; ++x) {
      const cv::Point p(x, y);
      // The outer ring carries no edge (the NMS never marks it either).
      if (depth_at(p) <= 0 || x == 0 || y == 0 || x == grey.cols - 1 || y == grey.rows - 1)
        continue;
      if (edge_at(p)) {
        obj.has_edge.at<uint8_t>(p) = 1;
        obj.orientation.at<uint8_t>(p) = thin.orientation.at<uint8_t>(p);
        continue;
      }
      for (int dy = -1; dy <= 1 && !obj.has_edge.at<uint8_t>(p); ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const cv::Point q(x + dx, y + dy);
          if ((dx == 0 && dy == 0) || !edge_at(q) || depth_at(q) > 0 || target(q) != p) continue;
          obj.has_edge.at<uint8_t>(p) = 1;
          obj.orientation.at<uint8_t>(p) = thin.orientation.at<uint8_t>(q);
          obj.offset.at<cv::Vec2b>(p) = cv::Vec2b(static_cast<uchar>(static_cast<int8_t>(dx)),
                                                  static_cast<uchar>(static_cast<int8_t>(dy)));
          break;
        }
    }
  obj.valid = true;
}

void ReferenceLikelihood::evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                                   std::vector<EdgeScore>& scores) {
  const Object& obj = *objects_.at(object);
  scores.assign(camera_T_object.size(), EdgeScore{});
  if (!obj.valid) return;
  for (size_t i = 0; i < camera_T_object.size(); ++i) scores[i] = score(obj, camera_T_object[i]);
}

EdgeScore ReferenceLikelihood::score(const Object& obj, const Isometry3d& pose) const {
  if (!pose.matrix().allFinite()) return {};
  const Camera& cam = *obj.working;
  const cv::Rect bounds = gl::MeshRenderer::projectedBounds(obj.renderer->mesh(), cam, pose, 0);
  if (bounds.area() <= 0) return {};

  // Nearest front-facing hit per pixel: triangles are visited one by one over their projected
  // pixel boxes, keeping the smallest ray parameter (plain ray casting, organised for speed).
  const Isometry3d object_T_camera = pose.inverse();
  const Eigen::Vector3d origin = object_T_camera.translation();
  const Eigen::Matrix3d to_object = object_T_camera.linear();
  cv::Mat best(bounds.size(), CV_64F, cv::Scalar(INFINITY));
  for (const Triangle& t : obj.triangles) {
    cv::Rect box = bounds;
    const Eigen::Vector3d pa = pose * t.a, pb = pose * t.b, pc = pose * t.c;
    if (pa.z() > 1e-9 && pb.z() > 1e-9 && pc.z() > 1e-9) {
      double u0 = INFINITY, v0 = INFINITY, u1 = -INFINITY, v1 = -INFINITY;
      for (const Eigen::Vector3d* p : {&pa, &pb, &pc}) {
        const Eigen::Vector2d uv = cam.project(*p);
        u0 = std::min(u0, uv.x());
        v0 = std::min(v0, uv.y());
        u1 = std::max(u1, uv.x());
        v1 = std::max(v1, uv.y());
      }
      const cv::Rect tri(
          cv::Point(static_cast<int>(std::floor(u0)) - 1, static_cast<int>(std::floor(v0)) - 1),
          cv::Point(static_cast<int>(std::ceil(u1)) + 2, static_cast<int>(std::ceil(v1)) + 2));
      box &= tri;
    }
    for (int y = box.y; y < box.y + box.height; ++y)
      for (int x = box.x; x < box.x + box.width; ++x) {
        const Eigen::Vector3d dir =
            to_object * Eigen::Vector3d((x - cam.cx()) / cam.fx(), (y - cam.cy()) / cam.fy(), 1.0);
        if (t.normal.dot(dir) >= 0) continue;  // back face (or edge-on): culled
        const std::optional<double> hit = intersect(origin, dir, t);
        double& b = best.at<double>(y - bounds.y, x - bounds.x);
        if (hit && *hit < b) b = *hit;
      }
  }

  const float* phi = edgeCorrelationTable();
  const cv::Rect camera_roi = camera_edges_.roi;
  EdgeScore s;
  for (int y = bounds.y; y < bounds.y + bounds.height; ++y)
    for (int x = bounds.x; x < bounds.x + bounds.width; ++x) {
      const double hit = best.at<double>(y - bounds.y, x - bounds.x);
      if (!std::isfinite(hit)) continue;
      const Eigen::Vector3d dir =
          to_object * Eigen::Vector3d((x - cam.cx()) / cam.fx(), (y - cam.cy()) / cam.fy(), 1.0);
      const Eigen::Vector3d q = obj.representative * (origin + hit * dir);
      if (q.z() <= 0) continue;
      const Eigen::Vector2d uv = cam.project(q);
      const cv::Point texel(static_cast<int>(std::floor(uv.x() + 0.5)) - obj.roi.x,
                            static_cast<int>(std::floor(uv.y() + 0.5)) - obj.roi.y);
      if (!cv::Rect(cv::Point(), obj.roi.size()).contains(texel)) continue;
      if (!obj.has_edge.at<uint8_t>(texel)) continue;
      const float z = obj.depth.at<float>(texel);
      if (std::abs(q.z() - z) > bias_.absolute_m + bias_.relative * z) continue;
      s.n += 1;
      const cv::Vec2b off = obj.offset.at<cv::Vec2b>(texel);
      const int wx = x + static_cast<int8_t>(off[0]), wy = y + static_cast<int8_t>(off[1]);
      // In float, as the shader does, so exact integer boundaries round the same way.
      const float inv_scale = static_cast<float>(1.0 / obj.scale);
      const cv::Point c(static_cast<int>(std::floor((wx + 0.5f) * inv_scale)) - camera_roi.x,
                        static_cast<int>(std::floor((wy + 0.5f) * inv_scale)) - camera_roi.y);
      if (camera_edges_.strength.empty() || !cv::Rect(cv::Point(), camera_roi.size()).contains(c))
        continue;
      const float strength = strength_of_distance_[camera_edges_.distance.at<uint8_t>(c)];
      const uint8_t code = static_cast<uint8_t>(obj.orientation.at<uint8_t>(texel) -
                                                camera_edges_.orientation.at<uint8_t>(c));
      s.m += strength * phi[code];
    }
  return s;
}

int ReferenceLikelihood::modelEdgeCount(int object) const {
  const Object& obj = *objects_.at(object);
  return obj.valid ? cv::countNonZero(obj.has_edge) : 0;
}

}  // namespace blort::test
