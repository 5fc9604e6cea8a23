#include "blort/tracker/cpu_likelihood.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"

namespace blort {

namespace {
/// Cosine of the angle (30 degrees) beyond which an edge between two faces is a sharp crease.
const float kSharpCos = static_cast<float>(std::cos(30.0 * M_PI / 180.0));
}  // namespace

/// A mesh edge that can appear in the image: a sharp crease or boundary (visible when one
/// adjacent face is front-facing) or a smooth edge (visible only on the contour, when exactly
/// one adjacent face is front-facing).
struct ModelEdge {
  Eigen::Vector3f a, b;
  Eigen::Vector3f normal_left, normal_right;
  float width_left, width_right;  // adjacent faces' extent across the edge (metres)
  bool sharp;
};

/// A mesh edge that can be visible near this frame's representative pose.
struct CpuLikelihood::GeometryCandidate {
  int edge = 0;              // index into Object::geometry
  float t0 = 0, t1 = 1;      // unoccluded span at the representative pose (edge parameter)
  float visible_px = 0;      // unoccluded projected length at the representative pose
  float samples_per_px = 1;  // sampling density along the projected edge
  // Both face normals and their offsets n . midpoint, so that a particle's facing test is two
  // dot products with its eye position.
  Eigen::Vector3f normal_left, normal_right;
  float offset_left = 0, offset_right = 0;
  bool sharp = false;
  Eigen::Vector3f mid;  // edge midpoint (view cosines, projected width)
};

/// Edge texture of one object for the current frame, as object-frame samples.
struct CpuLikelihood::Object {
  const gl::MeshRenderer* renderer;
  std::vector<ModelEdge> geometry;           // all potential contour / crease edges of the mesh
  std::vector<Eigen::Vector3f> face_normal;  // per mesh face (polygon), object frame
  std::vector<float> x, y, z;        // object-frame sample positions (SoA for vectorisation)
  std::vector<uint8_t> orientation;  // edge orientation code in the representative view
  std::vector<float> gx, gy;         // unit gradient there, with its sign (alignment)
  // Object-frame step along the edge on the surface (about 1 px long in the representative
  // view): evaluateViewCorrected projects it to get the edge's orientation in each pose's view.
  std::vector<float> tx, ty, tz;
  // Geometry edges of this frame: the edges that can be visible near the representative pose,
  // with the part of each that the model does not hide there.
  std::vector<GeometryCandidate> candidates;
};

namespace {

/// One model edge sample prepared for alignment: object-frame point and image-plane normal.
struct AlignSample {
  Eigen::Vector3d X;  // object frame
  Eigen::Vector2d normal;
  uint8_t code;  // orientation code of the normal
  double weight;
  bool signed_normal;  // texture edge: `normal` is the gradient direction, polarity included
};

/// A matched sample: Jacobian of its normal displacement by the twist (omega, t), distance.
struct AlignMatch {
  Vector6d J;
  double distance;
  double weight;
};

}  // namespace

struct CpuLikelihood::AlignScratch {
  std::vector<AlignSample> samples;
  std::vector<AlignMatch> matches;
  std::vector<double> abs_distances;
};

CpuLikelihood::CpuLikelihood(const Camera& camera, const EdgeParams& camera_edges,
                             const EdgeParams& model_edges, int max_model_points,
                             float geometry_edge_weight)
    : camera_(camera),
      camera_params_(camera_edges),
      model_params_(model_edges),
      max_model_points_(max_model_points),
      geometry_edge_weight_(geometry_edge_weight),
      align_scratch_(std::make_unique<AlignScratch>()) {
  setCoarseness(0.0);
}

void CpuLikelihood::setCoarseness(double coarseness) {
  const double t = std::clamp(coarseness, 0.0, 1.0);
  const bool coarse = camera_params_.coarse_spread_levels > 0;
  const double levels =
      coarse ? camera_params_.spread_levels +
                   t * (camera_params_.coarse_spread_levels - camera_params_.spread_levels)
             : camera_params_.spread_levels;
  const double decay =
      coarse ? camera_params_.spread_decay +
                   t * (camera_params_.coarse_spread_decay - camera_params_.spread_decay)
             : camera_params_.spread_decay;
  for (int code = 0; code < 256; ++code) {
    const double d = code / kDistanceUnitsPerPixel;
    strength_of_distance_[code] =
        (code == 255 || d > levels + 0.5) ? 0.0f : static_cast<float>(std::pow(decay, d));
  }
}

int CpuLikelihood::addObject(const gl::MeshRenderer& renderer) {
  objects_.push_back(std::make_unique<Object>());
  objects_.back()->renderer = &renderer;
  // Every edge between faces whose normals differ at all may become contour;
  // those beyond 30 degrees are sharp creases, always visible when one side faces the camera.
  const Mesh& mesh = renderer.mesh();
  objects_.back()->face_normal.assign(mesh.faceCount(), Eigen::Vector3f::UnitZ());
  for (size_t t = mesh.triangles.size(); t-- > 0;)  // the first triangle of each face wins
    objects_.back()->face_normal[mesh.triangle_face[t]] = mesh.triangleNormal(t);
  // The threshold is far below one facet of a finely tessellated cylinder (0.94 degrees at 384
  // faces), whose contour would otherwise vanish.
  for (const GeometryEdge& e : creaseEdges(renderer.mesh(), 0.05 * M_PI / 180.0)) {
    const bool boundary = e.normal_left == e.normal_right;
    objects_.back()->geometry.push_back(
        {e.a, e.b, e.normal_left, e.normal_right, e.width_left, e.width_right,
         boundary || e.normal_left.dot(e.normal_right) < kSharpCos});
  }
  return static_cast<int>(objects_.size()) - 1;
}

void CpuLikelihood::setFrame(const cv::Mat& grey, cv::Rect roi) {
  if (grey.cols != camera_.width() || grey.rows != camera_.height())
    throw Error("frame size does not match the camera");
  camera_thin_ = thinEdges(grey, roi, camera_params_);
  camera_edges_ = spreadEdges(camera_thin_, camera_params_);
}

void CpuLikelihood::setFrameForAlignment(const cv::Mat& grey, cv::Rect roi) {
  if (grey.cols != camera_.width() || grey.rows != camera_.height())
    throw Error("frame size does not match the camera");
  camera_thin_ = thinEdges(grey, roi, camera_params_);
  camera_edges_ = EdgeImage();  // evaluate() scores nothing until the next setFrame()
}

namespace {

/// Camera-frame step from the surface point X (face normal N, camera frame) to where the ray
/// through pixel (u, v) meets X's face plane: the surface direction that projects onto the image
/// step towards (u, v). Where that ray runs nearly inside the plane (a grazing face), the step is
/// taken in the fronto-parallel plane at X's depth instead.
Eigen::Vector3d surfaceStep(const Eigen::Vector3d& X, const Eigen::Vector3d& N, double u, double v,
                            const Camera& camera) {
  const Eigen::Vector3d ray((u - camera.cx()) / camera.fx(), (v - camera.cy()) / camera.fy(), 1.0);
  const double along = N.dot(ray);
  const double s = std::abs(along) > 0.05 * ray.norm() ? N.dot(X) / along : X.z();
  return ray * s - X;
}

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

// Pixels at least `margin` px away from the outline and from borders between faces that meet at
// a sharp crease (normals more than the sharp-edge angle apart): where the geometry samples are.
// Borders between the facets of a smooth surface (a cylinder's side, a scanned mesh) keep their
// texture edges, or a finely tessellated model would have almost none left.
cv::Mat faceInteriorMask(const cv::Mat& face_id, int margin,
                         const std::vector<Eigen::Vector3f>& face_normal, float sharp_cos) {
  cv::Mat border(face_id.size(), CV_8U, cv::Scalar(0));
  auto sharp = [&](int a, int b) {
    if (a == b) return false;
    if (a < 0 || b < 0) return true;
    return face_normal[a].dot(face_normal[b]) < sharp_cos;
  };
  for (int y = 0; y < face_id.rows; ++y)
    for (int x = 0; x < face_id.cols; ++x) {
      const int f = face_id.at<int>(y, x);
      const bool change = f < 0 || (x + 1 < face_id.cols && sharp(face_id.at<int>(y, x + 1), f)) ||
                          (y + 1 < face_id.rows && sharp(face_id.at<int>(y + 1, x), f));
      if (change) border.at<uint8_t>(y, x) = 255;
    }
  cv::dilate(border, border,
             cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)));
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

/// Deterministic pseudo-random number in [0, 1) for an edge index (splitmix64 finaliser).
float edgeHash(uint64_t i) {
  i += 0x9E3779B97F4A7C15ull;
  i = (i ^ (i >> 30)) * 0xBF58476D1CE4E5B9ull;
  i = (i ^ (i >> 27)) * 0x94D049BB133111EBull;
  return static_cast<float>((i ^ (i >> 31)) >> 40) / static_cast<float>(1ull << 24);
}

}  // namespace

void CpuLikelihood::thinGeometryCandidates(std::vector<GeometryCandidate>& candidates,
                                           int max_points) {
  double total_px = 0;
  for (const GeometryCandidate& g : candidates) total_px += g.visible_px;
  // One sample per projected pixel while the outline is at most max_points pixels long; above
  // the cap the samples are thinned uniformly (spacing total / cap), like the texture samples.
  // An edge that would get fewer than kMinEdgeSamples samples (the many short edges of a
  // complex model) is instead kept with probability expected / kMinEdgeSamples and sampled
  // kMinEdgeSamples times: the same expected samples per image area, but a fraction of the
  // per-edge work (facing test, projection, orientation) that dominated such models.
  const float spacing = static_cast<float>(std::max(1.0, total_px / std::max(1, max_points)));
  size_t kept = 0;
  for (size_t c = 0; c < candidates.size(); ++c) {
    GeometryCandidate& g = candidates[c];
    const float expected = g.visible_px / spacing;
    g.samples_per_px = 1.0f / spacing;
    if (spacing > 1.0f && expected < kMinEdgeSamples) {
      if (edgeHash(static_cast<uint64_t>(g.edge)) * kMinEdgeSamples >= expected) continue;
      g.samples_per_px = kMinEdgeSamples / std::max(1.0f, g.visible_px);
    }
    candidates[kept++] = g;
  }
  candidates.resize(kept);
}

void CpuLikelihood::buildGeometrySamples(Object& obj, const Isometry3d& camera_T_object,
                                         const gl::RenderedView& view) const {
  obj.candidates.clear();
  if (geometry_edge_weight_ <= 0) return;
  const Eigen::Isometry3f T = camera_T_object.cast<float>();
  const Eigen::Vector3f eye = camera_T_object.inverse().translation().cast<float>();
  // Candidates: edges visible at the representative pose or within ~15 degrees of becoming so
  // (the particles' spread), so that a particle turned a little still shows its new outline.
  const float near_grazing = static_cast<float>(std::sin(15.0 * M_PI / 180.0));
  for (size_t i = 0; i < obj.geometry.size(); ++i) {
    const ModelEdge& e = obj.geometry[i];
    const Eigen::Vector3f mid = 0.5f * (e.a + e.b);
    const Eigen::Vector3f to_eye = (eye - mid).normalized();
    const float l = e.normal_left.dot(to_eye), r = e.normal_right.dot(to_eye);
    const bool candidate =
        e.sharp ? std::max(l, r) > -near_grazing
                : (std::min(std::abs(l), std::abs(r)) < near_grazing || (l > 0) != (r > 0));
    if (!candidate) continue;
    const Eigen::Vector3f a = T * e.a, b = T * e.b;
    if (a.z() <= 1e-4f || b.z() <= 1e-4f) continue;
    const Eigen::Vector2d pa = camera_.project(a.cast<double>()),
                          pb = camera_.project(b.cast<double>());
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
    GeometryCandidate c;
    c.edge = static_cast<int>(i);
    c.t0 = t0;
    c.t1 = t1;
    c.normal_left = e.normal_left;
    c.normal_right = e.normal_right;
    c.offset_left = e.normal_left.dot(mid);
    c.offset_right = e.normal_right.dot(mid);
    c.sharp = e.sharp;
    c.mid = mid;
    c.visible_px = length * (t1 - t0);
    obj.candidates.push_back(c);
  }
  thinGeometryCandidates(obj.candidates, max_model_points_);
}

void CpuLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                      const gl::ShadingOptions& shading) {
  Object& obj = *objects_.at(object);
  obj.x.clear();
  obj.y.clear();
  obj.z.clear();
  obj.orientation.clear();
  obj.gx.clear();
  obj.gy.clear();
  obj.tx.clear();
  obj.ty.clear();
  obj.tz.clear();
  obj.candidates.clear();
  const cv::Rect roi =
      gl::MeshRenderer::projectedBounds(obj.renderer->mesh(), camera_, camera_T_object, 4);
  if (roi.width < 4 || roi.height < 4) return;
  const gl::RenderedView view = obj.renderer->render(camera_, camera_T_object, shading, roi);
  const cv::Mat grey = toGreyFloat(view.colour);
  cv::Mat interior;
  if (geometry_edge_weight_ > 0) {
    // Texture edges from face interiors only: face borders and the silhouette are sampled
    // explicitly per particle (see the class comment), so they must not count twice.
    interior = faceInteriorMask(view.face_id, 2, obj.face_normal, kSharpCos);
  }
  const EdgeImage thin =
      thinEdges(grey, cv::Rect(0, 0, grey.cols, grey.rows), model_params_, interior);

  std::vector<cv::Point> pixels;
  cv::findNonZero(thin.strength, pixels);
  // Uniform subsampling keeps the evaluation cost bounded for richly textured objects.
  buildGeometrySamples(obj, camera_T_object, view);
  const size_t stride =
      std::max<size_t>(1, (pixels.size() + max_model_points_ - 1) / max_model_points_);
  const Isometry3d object_T_camera = camera_T_object.inverse();
  const Eigen::Matrix3d object_R_camera = object_T_camera.linear();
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
    const cv::Vec2f gradient = thin.normal.at<cv::Vec2f>(p);
    obj.gx.push_back(gradient[0]);
    obj.gy.push_back(gradient[1]);
    // The edge runs across the gradient: lift a 1 px step along it onto the sample's face.
    const int face = view.face_id.at<int>(p);
    const Eigen::Vector3d face_normal =
        face >= 0 ? Eigen::Vector3d(camera_T_object.linear() * obj.face_normal[face].cast<double>())
                  : Eigen::Vector3d(-in_camera.normalized());
    const Eigen::Vector3d tangent =
        object_R_camera *
        surfaceStep(in_camera, face_normal, u - gradient[1], v + gradient[0], camera_);
    obj.tx.push_back(static_cast<float>(tangent.x()));
    obj.ty.push_back(static_cast<float>(tangent.y()));
    obj.tz.push_back(static_cast<float>(tangent.z()));
  }
}

void CpuLikelihood::evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                             std::vector<EdgeScore>& scores) {
  evaluateSamples<false>(object, camera_T_object, scores);
}

bool CpuLikelihood::evaluateViewCorrected(int object,
                                          const std::vector<Isometry3d>& camera_T_object,
                                          std::vector<EdgeScore>& scores) {
  evaluateSamples<true>(object, camera_T_object, scores);
  return true;
}

template <bool kViewCorrected>
void CpuLikelihood::evaluateSamples(int object, const std::vector<Isometry3d>& camera_T_object,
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
      const float pu = P[0][0] * X + P[0][1] * Y + P[0][2] * Z + P[0][3];
      const float pv = P[1][0] * X + P[1][1] * Y + P[1][2] * Z + P[1][3];
      const float fu = pu * inv, fv = pv * inv;
      if (!(fu >= -0.5f && fv >= -0.5f && fu < width - 0.5f && fv < height - 0.5f)) continue;
      n += 1.0f;  // rendered inside the image: counts as a visible model edge pixel
      uint8_t code = obj.orientation[k];
      if constexpr (kViewCorrected) {
        // The edge's orientation in this pose's view: project the surface step along it.
        const float TX = obj.tx[k], TY = obj.ty[k], TZ = obj.tz[k];
        const float inv_t = 1.0f / (w + P[2][0] * TX + P[2][1] * TY + P[2][2] * TZ);
        const float du = (pu + P[0][0] * TX + P[0][1] * TY + P[0][2] * TZ) * inv_t - fu;
        const float dv = (pv + P[1][0] * TX + P[1][1] * TY + P[1][2] * TZ) * inv_t - fv;
        code = orientationCode(-dv, du);
      }
      // Strength interpolated at the sub-pixel position: a smooth likelihood lets the particle
      // mean resolve sub-pixel motion.
      m += cameraMatch(distance, orient, stride, roi, lut, phi, fu, fv, code);
    }
    if (geometry_edge_weight_ > 0) {
      const EdgeScore g = scoreGeometryEdges(obj, camera_T_object[i], P);
      m += geometry_edge_weight_ * g.m;
      n += geometry_edge_weight_ * g.n;
    }
    scores[i] = {m, n};
  }
}

void CpuLikelihood::packObject(int object, PackedObject& out) const {
  const Object& obj = *objects_.at(object);
  out.samples.resize(obj.x.size());
  for (size_t k = 0; k < obj.x.size(); ++k)
    out.samples[k] = {obj.x[k], obj.y[k], obj.z[k], static_cast<float>(obj.orientation[k])};
  out.candidates.clear();
  out.candidates.reserve(obj.candidates.size() * kCandidateVec4s);
  for (const GeometryCandidate& c : obj.candidates) {
    const ModelEdge& e = obj.geometry[c.edge];
    out.candidates.emplace_back(e.a.x(), e.a.y(), e.a.z(), c.t0);
    out.candidates.emplace_back(e.b.x(), e.b.y(), e.b.z(), c.t1);
    out.candidates.emplace_back(c.normal_left.x(), c.normal_left.y(), c.normal_left.z(),
                                c.offset_left);
    out.candidates.emplace_back(c.normal_right.x(), c.normal_right.y(), c.normal_right.z(),
                                c.offset_right);
    out.candidates.emplace_back(c.mid.x(), c.mid.y(), c.mid.z(), c.samples_per_px);
    out.candidates.emplace_back(e.width_left, e.width_right, c.sharp ? 1.0f : 0.0f, 0.0f);
  }
}

float CpuLikelihood::edgeVisibility(const Object& obj, const GeometryCandidate& c,
                                    const Eigen::Vector3f& eye) const {
  // left/right: n . (eye - midpoint) = view cosine times the distance to the eye.
  const float left = c.normal_left.dot(eye) - c.offset_left;
  const float right = c.normal_right.dot(eye) - c.offset_right;
  if (!c.sharp) return (left > 0) != (right > 0) ? 1.0f : 0.0f;
  if (left <= 0 && right <= 0) return 0.0f;
  // A sharp edge whose front-facing faces are seen so obliquely that they are only a pixel or
  // two wide in the image lies next to those faces' other border, usually the outline: both
  // would match the same camera edge, and a pose turned to show a sliver of an extra face would
  // score that edge twice. The weight grows with the projected width of the widest
  // front-facing face, full from kFullWidthPx.
  const float distance_sq = std::max(1e-12f, (eye - c.mid).squaredNorm());
  const ModelEdge& e = obj.geometry[c.edge];
  const float widest =
      std::max(left > 0 ? left * e.width_left : 0.0f, right > 0 ? right * e.width_right : 0.0f);
  const float width_px = widest * static_cast<float>(camera_.fx()) / distance_sq;
  return std::min(1.0f, width_px / kFullWidthPx);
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
  const float width = static_cast<float>(camera_.width()),
              height = static_cast<float>(camera_.height());
  for (const GeometryCandidate& c : obj.candidates) {
    // Visible in this particle's view: a sharp edge with a front-facing side, or a smooth edge
    // on the contour (exactly one side front-facing).
    const float weight = edgeVisibility(obj, c, eye);
    if (weight <= 0.0f) continue;
    const ModelEdge& e = obj.geometry[c.edge];
    float ua, va, ub, vb;
    if (!project(e.a, ua, va) || !project(e.b, ub, vb)) continue;
    const float du = ub - ua, dv = vb - va;
    const float length = std::sqrt(du * du + dv * dv);
    if (length < 1.0f) continue;
    // Sampled at this particle's scale (one sample per projected pixel of the unoccluded span),
    // with the gradient orientation normal to the projected line: how the outline grows and
    // turns is what tells poses apart.
    const uint8_t code = orientationCode(-dv, du);
    const float t0 = c.t0, span = c.t1 - t0;
    const int samples = static_cast<int>(length * span * c.samples_per_px);
    for (int k = 0; k < samples; ++k) {
      const float t = t0 + span * (k + 0.5f) / samples;
      const float fu = ua + t * du, fv = va + t * dv;
      if (!(fu >= -0.5f && fv >= -0.5f && fu < width - 0.5f && fv < height - 0.5f)) continue;
      score.n += weight;
      score.m += weight * cameraMatch(distance, orient, stride, roi, lut, phi, fu, fv, code);
    }
  }
  return score;
}

namespace {

/// Signed distance along `normal` from (u, v) to the nearest thin camera edge of compatible
/// orientation within `reach` px; false if there is none.
bool searchAlongNormal(const EdgeImage& thin, const float* phi, float min_phi, float min_cosine,
                       double u, double v, const AlignSample& sample, double reach,
                       double& distance) {
  const Eigen::Vector2d& normal = sample.normal;
  const cv::Rect& roi = thin.roi;
  // Half-pixel steps so a one-pixel-thin diagonal edge cannot be stepped over.
  const int steps = static_cast<int>(reach * 2.0);
  for (int k = 0; k <= steps; ++k) {
    for (int sign : {1, -1}) {
      if (k == 0 && sign < 0) continue;
      const double s = sign * 0.5 * k;
      const int x = static_cast<int>(std::lround(u + s * normal.x())) - roi.x;
      const int y = static_cast<int>(std::lround(v + s * normal.y())) - roi.y;
      if (x < 0 || y < 0 || x >= roi.width || y >= roi.height) continue;
      if (!thin.strength.at<uint8_t>(y, x)) continue;
      if (sample.signed_normal) {
        // A texture edge keeps its polarity (dark to light) from the representative view to
        // the camera image: half of the neighbouring texture edges are ruled out by it.
        const cv::Vec2f g = thin.normal.at<cv::Vec2f>(y, x);
        if (g[0] * normal.x() + g[1] * normal.y() < min_cosine) continue;
      } else if (phi[static_cast<uint8_t>(sample.code - thin.orientation.at<uint8_t>(y, x))] <
                 min_phi) {
        continue;  // outline and creases: polarity depends on the background
      }
      const cv::Vec2f off = thin.offset.at<cv::Vec2f>(y, x);
      const double ex = x + roi.x + off[0], ey = y + roi.y + off[1];
      distance = (ex - u) * normal.x() + (ey - v) * normal.y();
      return true;
    }
  }
  return false;
}

}  // namespace

int CpuLikelihood::align(int object, Isometry3d& camera_T_object,
                         const Eigen::Vector3d& object_centre, const AlignmentParams& params) {
  const Object& obj = *objects_.at(object);
  if (camera_thin_.strength.empty() || params.iterations <= 0) return 0;
  const float* phi = edgeCorrelationTable();
  // Phi = 1 - 2 delta / pi: orientation differences up to max_angle_deg are compatible.
  const float min_phi = static_cast<float>(1.0 - 2.0 * params.max_angle_deg / 180.0);
  const float min_cosine = static_cast<float>(std::cos(params.max_angle_deg * M_PI / 180.0));
  const double fx = camera_.fx(), fy = camera_.fy(), cx = camera_.cx(), cy = camera_.cy();
  // Scratch buffers kept across frames: no per-frame allocation once warmed up.
  std::vector<AlignSample>& samples = align_scratch_->samples;
  std::vector<AlignMatch>& matches = align_scratch_->matches;
  std::vector<double>& abs_distances = align_scratch_->abs_distances;
  int matched = 0;
  Isometry3d T = camera_T_object;
  for (int it = 0; it < params.iterations; ++it) {
    const double reach = params.iterations > 1
                             ? params.search_px + (params.final_search_px - params.search_px) * it /
                                                      (params.iterations - 1)
                             : params.final_search_px;
    // Samples at the current pose: texture edge points keep the normal they had in the
    // representative view (a few degrees off at most); geometry edges get theirs from the
    // projected line, and only those visible at this pose take part.
    samples.clear();
    for (size_t k = 0; k < obj.x.size(); ++k) {
      samples.push_back({Eigen::Vector3d(obj.x[k], obj.y[k], obj.z[k]),
                         Eigen::Vector2d(obj.gx[k], obj.gy[k]), obj.orientation[k], 1.0, true});
    }
    if (geometry_edge_weight_ > 0) {
      const Eigen::Vector3f eye = T.inverse().translation().cast<float>();
      const bool textured = obj.x.size() >= 100;
      for (const GeometryCandidate& c : obj.candidates) {
        const float visibility = edgeVisibility(obj, c, eye);
        if (visibility <= 0.0f) continue;
        // Creases between two visible faces often show little contrast in the camera image,
        // and the nearest edge along their normal is then a texture line painted beside them:
        // a consistent pull. Where texture samples cover the faces, only the outline (one
        // face turned away) joins from the geometry.
        if (textured && c.sharp && c.normal_left.dot(eye) > c.offset_left &&
            c.normal_right.dot(eye) > c.offset_right)
          continue;
        const ModelEdge& e = obj.geometry[c.edge];
        const Eigen::Vector3d a = T * e.a.cast<double>(), b = T * e.b.cast<double>();
        if (a.z() <= 1e-4 || b.z() <= 1e-4) continue;
        const Eigen::Vector2d d = camera_.project(b) - camera_.project(a);
        const double length = d.norm();
        if (length < 2.0) continue;
        const Eigen::Vector2d normal(-d.y() / length, d.x() / length);
        const uint8_t code =
            orientationCode(static_cast<float>(normal.x()), static_cast<float>(normal.y()));
        const double t0 = c.t0, span = c.t1 - t0;
        // Every second pixel is plenty for a least-squares fit and halves the cost.
        const int count = static_cast<int>(0.5 * length * span * c.samples_per_px);
        for (int k = 0; k < count; ++k) {
          const double t = t0 + span * (k + 0.5) / count;
          samples.push_back({(e.a + static_cast<float>(t) * (e.b - e.a)).cast<double>(), normal,
                             code, 2.0 * geometry_edge_weight_ * visibility, false});
        }
      }
    }
    const Eigen::Vector3d centre = T * object_centre;
    matches.clear();
    for (const AlignSample& smp : samples) {
      const Eigen::Vector3d Xc = T * smp.X;
      if (Xc.z() <= 1e-4) continue;
      const double iz = 1.0 / Xc.z();
      const double u = fx * Xc.x() * iz + cx, v = fy * Xc.y() * iz + cy;
      double dist = 0;
      if (!searchAlongNormal(camera_thin_, phi, min_phi, min_cosine, u, v, smp, reach, dist))
        continue;
      // d(u,v)/dXc, projected on the normal; dXc/d(omega, t) = [-(Xc - centre)x, I].
      const Eigen::Vector3d dproj(
          smp.normal.x() * fx * iz, smp.normal.y() * fy * iz,
          -(smp.normal.x() * fx * Xc.x() + smp.normal.y() * fy * Xc.y()) * iz * iz);
      AlignMatch m;
      m.J.head<3>() = (Xc - centre).cross(dproj);  // dproj . (-(r x omega)) = (r x dproj) . omega
      m.J.tail<3>() = dproj;
      m.distance = dist;
      m.weight = smp.weight;
      matches.push_back(m);
    }
    matched = static_cast<int>(matches.size());
    if (matched < 12) return 0;
    // Tukey's biweight with a scale from the median absolute distance: wrong matches (the
    // nearest edge is a neighbouring texture edge) get no weight, whatever the search reach.
    abs_distances.clear();
    for (const AlignMatch& m : matches) abs_distances.push_back(std::abs(m.distance));
    std::nth_element(abs_distances.begin(), abs_distances.begin() + abs_distances.size() / 2,
                     abs_distances.end());
    const double tukey = std::clamp(4.685 * 1.4826 * abs_distances[abs_distances.size() / 2], 1.0,
                                    std::max(1.0, reach));
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Vector6d g = Vector6d::Zero();
    for (const AlignMatch& m : matches) {
      const double q = m.distance / tukey;
      if (std::abs(q) >= 1) continue;
      const double w = m.weight * (1 - q * q) * (1 - q * q);
      H.selfadjointView<Eigen::Upper>().rankUpdate(m.J, w);
      g += w * m.distance * m.J;  // the model point should move by +distance along its normal
    }
    H = H.selfadjointView<Eigen::Upper>();
    // Levenberg damping keeps weakly observed directions (depth) from jumping on noisy matches.
    H.diagonal() *= 1.0 + 0.05;
    H.diagonal().array() += 1e-9 * H.diagonal().maxCoeff();
    const Vector6d delta = H.ldlt().solve(g);
    if (!delta.allFinite()) return 0;
    Isometry3d step = Isometry3d::Identity();
    step.linear() = so3Exp(delta.head<3>());
    step.translation() = centre - step.linear() * centre + delta.tail<3>();
    T = orthonormalized(step * T);
  }
  camera_T_object = T;
  return matched;
}

CpuLikelihood::~CpuLikelihood() = default;  // here, where AlignScratch is complete

size_t CpuLikelihood::modelEdgeCount(int object) const { return objects_.at(object)->x.size(); }

const EdgeImage& CpuLikelihood::cameraEdges() const { return camera_edges_; }

}  // namespace blort
