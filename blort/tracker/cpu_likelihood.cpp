#include "blort/tracker/cpu_likelihood.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"

namespace blort {

/// A mesh edge that can appear in the image: a sharp crease or boundary (visible when one
/// adjacent face is front-facing) or a smooth edge (visible only on the contour, when exactly
/// one adjacent face is front-facing).
struct ModelEdge {
  Eigen::Vector3f a, b;
  Eigen::Vector3f normal_left, normal_right;
  bool sharp;
};

/// Edge texture of one object for the current frame, as object-frame samples.
struct CpuLikelihood::Object {
  const gl::MeshRenderer* renderer;
  std::vector<ModelEdge> geometry;    // all potential contour / crease edges of the mesh
  std::vector<float> x, y, z;         // object-frame sample positions (SoA for vectorisation)
  std::vector<uint8_t> orientation;   // edge orientation code in the representative view
  // Geometry edges of this frame: the edges that can be visible near the representative pose,
  // with the part of each that the model does not hide there.
  std::vector<int> candidates;        // indices into `geometry`
  std::vector<float> cand_t0, cand_t1;  // unoccluded span of each candidate (edge parameter)
  float geometry_spacing = 1.0f;      // pixels per geometry sample (1, or more above the cap)
  // Per candidate: both face normals and their offsets n . midpoint, so that a particle's
  // facing test is two dot products with its eye position.
  std::vector<Eigen::Vector3f> cand_normal_left, cand_normal_right;
  std::vector<float> cand_offset_left, cand_offset_right;
  std::vector<uint8_t> cand_sharp;
};

CpuLikelihood::CpuLikelihood(const Camera& camera, const EdgeParams& camera_edges,
                             const EdgeParams& model_edges, int max_model_points,
                             float geometry_edge_weight)
    : camera_(camera),
      camera_params_(camera_edges),
      model_params_(model_edges),
      max_model_points_(max_model_points),
      geometry_edge_weight_(geometry_edge_weight) {
  setCoarseness(0.0);
}

void CpuLikelihood::setCoarseness(double coarseness) {
  const double t = std::clamp(coarseness, 0.0, 1.0);
  const bool coarse = camera_params_.coarse_spread_levels > 0;
  const double levels = coarse ? camera_params_.spread_levels +
                                     t * (camera_params_.coarse_spread_levels - camera_params_.spread_levels)
                               : camera_params_.spread_levels;
  const double decay = coarse ? camera_params_.spread_decay +
                                    t * (camera_params_.coarse_spread_decay - camera_params_.spread_decay)
                              : camera_params_.spread_decay;
  for (int code = 0; code < 256; ++code) {
    const double d = code / kDistanceUnitsPerPixel;
    strength_of_distance_[code] = (code == 255 || d > levels + 0.5) ? 0.0f : static_cast<float>(std::pow(decay, d));
  }
}

CpuLikelihood::~CpuLikelihood() = default;

int CpuLikelihood::addObject(const gl::MeshRenderer& renderer) {
  objects_.push_back(std::make_unique<Object>());
  objects_.back()->renderer = &renderer;
  // Every edge between faces whose normals differ at all may become contour;
  // those beyond 30 degrees are sharp creases, always visible when one side faces the camera.
  const double sharp_cos = std::cos(30.0 * M_PI / 180.0);
  // The threshold is far below one facet of a finely tessellated cylinder (0.94 degrees at 384
  // faces), whose contour would otherwise vanish.
  for (const GeometryEdge& e : creaseEdges(renderer.mesh(), 0.05 * M_PI / 180.0)) {
    const bool boundary = e.normal_left == e.normal_right;
    objects_.back()->geometry.push_back(
        {e.a, e.b, e.normal_left, e.normal_right, boundary || e.normal_left.dot(e.normal_right) < sharp_cos});
  }
  return static_cast<int>(objects_.size()) - 1;
}

void CpuLikelihood::setFrame(const cv::Mat& grey, cv::Rect roi) {
  if (grey.cols != camera_.width() || grey.rows != camera_.height())
    throw Error("frame size does not match the camera");
  camera_edges_ = spreadEdges(thinEdges(grey, roi, camera_params_), camera_params_);
}

namespace {

// Depth of an edge pixel; silhouette edges may fall just outside the object, so take the
// nearest object depth in the 3x3 neighbourhood.
float edgeDepth(const cv::Mat& depth, int x, int y) {
  float d = depth.at<float>(y, x);
  if (d > 0) return d;
  float best = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int xx = x + dx, yy = y + dy;
      if (xx < 0 || yy < 0 || xx >= depth.cols || yy >= depth.rows) continue;
      const float v = depth.at<float>(yy, xx);
      if (v > 0 && (best == 0 || v < best)) best = v;
    }
  return best;
}

// Pixels at least `margin` px away from any change of face id (and not background).
cv::Mat faceInteriorMask(const cv::Mat& face_id, int margin) {
  cv::Mat border(face_id.size(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < face_id.rows; ++y)
    for (int x = 0; x < face_id.cols; ++x) {
      const int f = face_id.at<int>(y, x);
      const bool change = f < 0 || (x + 1 < face_id.cols && face_id.at<int>(y, x + 1) != f) ||
                          (y + 1 < face_id.rows && face_id.at<int>(y + 1, x) != f);
      if (change) border.at<uint8_t>(y, x) = 255;
    }
  cv::dilate(border, border, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)));
  return border == 0;
}

/// Camera edge score at a sub-pixel position of the ROI: strength (bilinear over the distance
/// LUT) times Phi of the nearest pixel's orientation against `code`. 0 outside the ROI.
inline float cameraMatch(const uint8_t* distance, const uint8_t* orient, size_t stride,
                         const cv::Rect& roi, const float* lut, const float* phi, float fu,
                         float fv, uint8_t code) {
  const float ru = fu - roi.x, rv = fv - roi.y;
  if (!(ru >= 0.0f && rv >= 0.0f && ru < roi.width - 1.0f && rv < roi.height - 1.0f)) return 0.0f;
  const int iu = static_cast<int>(ru), iv = static_cast<int>(rv);
  const float au = ru - iu, av = rv - iv;
  const uint8_t* d0 = distance + iv * stride + iu;
  const float s = (1.0f - av) * ((1.0f - au) * lut[d0[0]] + au * lut[d0[1]]) +
                  av * ((1.0f - au) * lut[d0[stride]] + au * lut[d0[stride + 1]]);
  if (s <= 0.0f) return 0.0f;
  const size_t nearest = (iv + (av >= 0.5f)) * stride + iu + (au >= 0.5f);
  return s * phi[static_cast<uint8_t>(code - orient[nearest])];
}

/// True when a camera-frame point is hidden behind the rendered surface of the representative
/// view: every pixel of its 4-neighbourhood shows the object clearly in front of it.
bool occludedInView(const cv::Mat& depth, float u, float v, float z) {
  const int x = static_cast<int>(std::lround(u)), y = static_cast<int>(std::lround(v));
  const float tolerance = 0.002f + 0.01f * z;  // depth quantisation and grazing faces
  const int dx[5] = {0, 1, -1, 0, 0}, dy[5] = {0, 0, 0, 1, -1};
  for (int k = 0; k < 5; ++k) {
    const int xx = x + dx[k], yy = y + dy[k];
    if (xx < 0 || yy < 0 || xx >= depth.cols || yy >= depth.rows) return false;
    const float d = depth.at<float>(yy, xx);
    if (d <= 0 || d >= z - tolerance) return false;
  }
  return true;
}

}  // namespace

void CpuLikelihood::buildGeometrySamples(Object& obj, const Isometry3d& camera_T_object,
                                         const gl::RenderedView& view) const {
  obj.candidates.clear();
  obj.cand_normal_left.clear();
  obj.cand_normal_right.clear();
  obj.cand_offset_left.clear();
  obj.cand_offset_right.clear();
  obj.cand_sharp.clear();
  obj.cand_t0.clear();
  obj.cand_t1.clear();
  obj.geometry_spacing = 1.0f;
  if (geometry_edge_weight_ <= 0) return;
  const Eigen::Isometry3f T = camera_T_object.cast<float>();
  const Eigen::Vector3f eye = camera_T_object.inverse().translation().cast<float>();
  // Candidates: edges visible at the representative pose or within ~15 degrees of becoming so
  // (the particles' spread), so that a particle turned a little still shows its new outline.
  const float near_grazing = static_cast<float>(std::sin(15.0 * M_PI / 180.0));
  double total_px = 0;
  for (size_t i = 0; i < obj.geometry.size(); ++i) {
    const ModelEdge& e = obj.geometry[i];
    const Eigen::Vector3f mid = 0.5f * (e.a + e.b);
    const Eigen::Vector3f to_eye = (eye - mid).normalized();
    const float l = e.normal_left.dot(to_eye), r = e.normal_right.dot(to_eye);
    const bool candidate = e.sharp ? std::max(l, r) > -near_grazing
                                   : (std::min(std::abs(l), std::abs(r)) < near_grazing || (l > 0) != (r > 0));
    if (!candidate) continue;
    const Eigen::Vector3f a = T * e.a, b = T * e.b;
    if (a.z() <= 1e-4f || b.z() <= 1e-4f) continue;
    const Eigen::Vector2d pa = camera_.project(a.cast<double>()), pb = camera_.project(b.cast<double>());
    const float length = static_cast<float>((pb - pa).norm());
    // Parts hidden by other parts of the model (non-convex meshes, scenes) never match: keep the
    // span of the edge between its first and last unoccluded pixel. Only edges facing the
    // camera here can be tested; one that faces away is behind its own faces at this pose but
    // becomes outline for a particle turned to show it.
    float t0 = 0.0f, t1 = 1.0f;
    const bool visible_here = e.sharp ? std::max(l, r) > 0 : (l > 0) != (r > 0);
    if (visible_here && length >= 1.0f) {
      const int steps = static_cast<int>(length) + 1;
      int first = -1, last = -1;
      for (int k = 0; k < steps; ++k) {
        const float t = (k + 0.5f) / steps;
        const Eigen::Vector3f C = a + t * (b - a);
        const Eigen::Vector2d uv = camera_.project(C.cast<double>());
        if (occludedInView(view.depth, static_cast<float>(uv.x()) - view.roi.x,
                           static_cast<float>(uv.y()) - view.roi.y, C.z()))
          continue;
        if (first < 0) first = k;
        last = k;
      }
      if (first < 0) continue;  // hidden all along
      t0 = static_cast<float>(first) / steps;
      t1 = static_cast<float>(last + 1) / steps;
    }
    obj.candidates.push_back(static_cast<int>(i));
    obj.cand_normal_left.push_back(e.normal_left);
    obj.cand_normal_right.push_back(e.normal_right);
    obj.cand_offset_left.push_back(e.normal_left.dot(mid));
    obj.cand_offset_right.push_back(e.normal_right.dot(mid));
    obj.cand_sharp.push_back(e.sharp);
    obj.cand_t0.push_back(t0);
    obj.cand_t1.push_back(t1);
    total_px += length * (t1 - t0);
  }
  // One sample per projected pixel, thinned uniformly when the outline is longer than
  // max_model_points pixels (complex models), like the texture samples.
  obj.geometry_spacing = static_cast<float>(std::max(1.0, total_px / std::max(1, max_model_points_)));
}

void CpuLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                      const gl::ShadingOptions& shading) {
  Object& obj = *objects_.at(object);
  obj.x.clear();
  obj.y.clear();
  obj.z.clear();
  obj.orientation.clear();
  obj.candidates.clear();
  const cv::Rect roi = gl::MeshRenderer::projectedBounds(obj.renderer->mesh(), camera_,
                                                         camera_T_object, 4);
  if (roi.width < 4 || roi.height < 4) return;
  const gl::RenderedView view = obj.renderer->render(camera_, camera_T_object, shading, roi);
  const cv::Mat grey = toGreyFloat(view.colour);
  cv::Mat interior;
  if (geometry_edge_weight_ > 0) {
    // Texture edges from face interiors only: face borders and the silhouette are sampled
    // explicitly per particle (see the class comment), so they must not count twice.
    interior = faceInteriorMask(view.face_id, 2);
  }
  const EdgeImage thin = thinEdges(grey, cv::Rect(0, 0, grey.cols, grey.rows), model_params_, interior);

  std::vector<cv::Point> pixels;
  cv::findNonZero(thin.strength, pixels);
  // Uniform subsampling keeps the evaluation cost bounded for richly textured objects.
  buildGeometrySamples(obj, camera_T_object, view);
  const size_t stride = std::max<size_t>(1, (pixels.size() + max_model_points_ - 1) / max_model_points_);
  const Isometry3d object_T_camera = camera_T_object.inverse();
  for (size_t i = 0; i < pixels.size(); i += stride) {
    const cv::Point p = pixels[i];
    const float d = edgeDepth(view.depth, p.x, p.y);
    if (d <= 0) continue;
    const cv::Vec2f off = thin.offset.empty() ? cv::Vec2f(0, 0) : thin.offset.at<cv::Vec2f>(p);
    const double u = p.x + off[0] + roi.x, v = p.y + off[1] + roi.y;
    const Eigen::Vector3d in_camera((u - camera_.cx()) / camera_.fx() * d,
                                    (v - camera_.cy()) / camera_.fy() * d, d);
    const Eigen::Vector3d X = object_T_camera * in_camera;
    obj.x.push_back(static_cast<float>(X.x()));
    obj.y.push_back(static_cast<float>(X.y()));
    obj.z.push_back(static_cast<float>(X.z()));
    obj.orientation.push_back(thin.orientation.at<uint8_t>(p));
  }
}

void CpuLikelihood::evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                             std::vector<EdgeScore>& scores) {
  const Object& obj = *objects_.at(object);
  scores.assign(camera_T_object.size(), EdgeScore{});
  const int count = static_cast<int>(obj.x.size());
  if (camera_edges_.strength.empty() || (count == 0 && obj.candidates.empty())) return;
  const float* phi = edgeCorrelationTable();
  const cv::Rect roi = camera_edges_.roi;
  const int width = camera_.width(), height = camera_.height();
  const float fx = static_cast<float>(camera_.fx()), fy = static_cast<float>(camera_.fy());
  const float cx = static_cast<float>(camera_.cx()), cy = static_cast<float>(camera_.cy());
  const uint8_t* distance = camera_edges_.distance.data;
  const uint8_t* orient = camera_edges_.orientation.data;
  const size_t stride = camera_edges_.distance.step;
  const float* lut = strength_of_distance_;

// Dynamic chunks: on a loaded 2-core machine a descheduled thread must not stall the batch.
#pragma omp parallel for schedule(dynamic, 4)
  for (int i = 0; i < static_cast<int>(camera_T_object.size()); ++i) {
    const Eigen::Matrix4f T = camera_T_object[i].matrix().cast<float>();
    // Rows of K*[R|t], so a sample projects with 9 multiply-adds and one division.
    float P[3][4];
    for (int c = 0; c < 4; ++c) {
      P[0][c] = fx * T(0, c) + cx * T(2, c);
      P[1][c] = fy * T(1, c) + cy * T(2, c);
      P[2][c] = T(2, c);
    }
    float m = 0, n = 0;
    for (int k = 0; k < count; ++k) {
      const float X = obj.x[k], Y = obj.y[k], Z = obj.z[k];
      const float w = P[2][0] * X + P[2][1] * Y + P[2][2] * Z + P[2][3];
      if (w <= 1e-4f) continue;
      const float inv = 1.0f / w;
      const float fu = (P[0][0] * X + P[0][1] * Y + P[0][2] * Z + P[0][3]) * inv;
      const float fv = (P[1][0] * X + P[1][1] * Y + P[1][2] * Z + P[1][3]) * inv;
      if (!(fu >= -0.5f && fv >= -0.5f && fu < width - 0.5f && fv < height - 0.5f)) continue;
      n += 1.0f;  // rendered inside the image: counts as a visible model edge pixel
      // Strength interpolated at the sub-pixel position: a smooth likelihood lets the particle
      // mean resolve sub-pixel motion.
      m += cameraMatch(distance, orient, stride, roi, lut, phi, fu, fv, obj.orientation[k]);
    }
    if (geometry_edge_weight_ > 0) {
      const EdgeScore g = scoreGeometryEdges(obj, camera_T_object[i], P);
      m += geometry_edge_weight_ * g.m;
      n += geometry_edge_weight_ * g.n;
    }
    scores[i] = {m, n};
  }
}

EdgeScore CpuLikelihood::scoreGeometryEdges(const Object& obj, const Isometry3d& camera_T_object,
                                            const float (&P)[3][4]) const {
  EdgeScore score;
  const float* phi = edgeCorrelationTable();
  const cv::Rect roi = camera_edges_.roi;
  const uint8_t* distance = camera_edges_.distance.data;
  const uint8_t* orient = camera_edges_.orientation.data;
  const size_t stride = camera_edges_.distance.step;
  const float* lut = strength_of_distance_;
  const Eigen::Vector3f eye = (camera_T_object.inverse().translation()).cast<float>();
  auto project = [&](const Eigen::Vector3f& X, float& u, float& v) {
    const float w = P[2][0] * X.x() + P[2][1] * X.y() + P[2][2] * X.z() + P[2][3];
    if (w <= 1e-4f) return false;
    u = (P[0][0] * X.x() + P[0][1] * X.y() + P[0][2] * X.z() + P[0][3]) / w;
    v = (P[1][0] * X.x() + P[1][1] * X.y() + P[1][2] * X.z() + P[1][3]) / w;
    return true;
  };
  const float width = static_cast<float>(camera_.width()), height = static_cast<float>(camera_.height());
  for (size_t c = 0; c < obj.candidates.size(); ++c) {
    // Visible in this particle's view: a sharp edge with a front-facing side, or a smooth edge
    // on the contour (exactly one side front-facing).
    const bool front_left = obj.cand_normal_left[c].dot(eye) > obj.cand_offset_left[c];
    const bool front_right = obj.cand_normal_right[c].dot(eye) > obj.cand_offset_right[c];
    const bool visible = obj.cand_sharp[c] ? (front_left || front_right) : (front_left != front_right);
    if (!visible) continue;
    const ModelEdge& e = obj.geometry[obj.candidates[c]];
    float ua, va, ub, vb;
    if (!project(e.a, ua, va) || !project(e.b, ub, vb)) continue;
    const float du = ub - ua, dv = vb - va;
    const float length = std::sqrt(du * du + dv * dv);
    if (length < 1.0f) continue;
    // Sampled at this particle's scale (one sample per projected pixel of the unoccluded span),
    // with the gradient orientation normal to the projected line: how the outline grows and
    // turns is what tells poses apart.
    const uint8_t code = orientationCode(-dv, du);
    const float t0 = obj.cand_t0[c], span = obj.cand_t1[c] - t0;
    const int samples = static_cast<int>(length * span / obj.geometry_spacing);
    for (int k = 0; k < samples; ++k) {
      const float t = t0 + span * (k + 0.5f) / samples;
      const float fu = ua + t * du, fv = va + t * dv;
      if (!(fu >= -0.5f && fv >= -0.5f && fu < width - 0.5f && fv < height - 0.5f)) continue;
      score.n += 1.0f;
      score.m += cameraMatch(distance, orient, stride, roi, lut, phi, fu, fv, code);
    }
  }
  return score;
}

size_t CpuLikelihood::modelEdgeCount(int object) const { return objects_.at(object)->x.size(); }

const EdgeImage& CpuLikelihood::cameraEdges() const { return camera_edges_; }

}  // namespace blort
