#include "blort/tracker/cpu_likelihood.h"

#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"

namespace blort {

/// Edge texture of one object for the current frame, as object-frame samples.
struct CpuLikelihood::Object {
  const gl::MeshRenderer* renderer;
  std::vector<float> x, y, z;         // object-frame sample positions (SoA for vectorisation)
  std::vector<uint8_t> orientation;   // edge orientation code in the representative view
};

CpuLikelihood::CpuLikelihood(const Camera& camera, const EdgeParams& camera_edges,
                             const EdgeParams& model_edges, int max_model_points)
    : camera_(camera),
      camera_params_(camera_edges),
      model_params_(model_edges),
      max_model_points_(max_model_points) {}

CpuLikelihood::~CpuLikelihood() = default;

int CpuLikelihood::addObject(const gl::MeshRenderer& renderer) {
  objects_.push_back(std::make_unique<Object>());
  objects_.back()->renderer = &renderer;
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

}  // namespace

void CpuLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                      const gl::ShadingOptions& shading) {
  Object& obj = *objects_.at(object);
  obj.x.clear();
  obj.y.clear();
  obj.z.clear();
  obj.orientation.clear();
  const cv::Rect roi = gl::MeshRenderer::projectedBounds(obj.renderer->mesh(), camera_,
                                                         camera_T_object, 4);
  if (roi.width < 4 || roi.height < 4) return;
  const gl::RenderedView view = obj.renderer->render(camera_, camera_T_object, shading, roi);
  const cv::Mat grey = toGreyFloat(view.colour);
  const EdgeImage thin = thinEdges(grey, cv::Rect(0, 0, grey.cols, grey.rows), model_params_);

  std::vector<cv::Point> pixels;
  cv::findNonZero(thin.strength, pixels);
  // Uniform subsampling keeps the evaluation cost bounded for richly textured objects.
  const size_t stride = std::max<size_t>(1, (pixels.size() + max_model_points_ - 1) / max_model_points_);
  const Isometry3d object_T_camera = camera_T_object.inverse();
  for (size_t i = 0; i < pixels.size(); i += stride) {
    const cv::Point p = pixels[i];
    const float d = edgeDepth(view.depth, p.x, p.y);
    if (d <= 0) continue;
    const double u = p.x + roi.x, v = p.y + roi.y;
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
  if (count == 0 || camera_edges_.strength.empty()) return;
  const float* phi = edgeCorrelationTable();
  const cv::Rect roi = camera_edges_.roi;
  const int width = camera_.width(), height = camera_.height();
  const float fx = static_cast<float>(camera_.fx()), fy = static_cast<float>(camera_.fy());
  const float cx = static_cast<float>(camera_.cx()), cy = static_cast<float>(camera_.cy());
  const uint8_t* strength = camera_edges_.strength.data;
  const uint8_t* orient = camera_edges_.orientation.data;
  const size_t stride = camera_edges_.strength.step;

#pragma omp parallel for schedule(static)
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
      // Strength bilinearly interpolated at the sub-pixel position (a smooth likelihood lets the
      // particle mean resolve sub-pixel motion); orientation from the nearest pixel.
      const float ru = fu - roi.x, rv = fv - roi.y;
      if (!(ru >= 0.0f && rv >= 0.0f && ru < roi.width - 1.0f && rv < roi.height - 1.0f)) continue;
      const int iu = static_cast<int>(ru), iv = static_cast<int>(rv);
      const float au = ru - iu, av = rv - iv;
      const uint8_t* s0 = strength + iv * stride + iu;
      const float s = (1.0f - av) * ((1.0f - au) * s0[0] + au * s0[1]) +
                      av * ((1.0f - au) * s0[stride] + au * s0[stride + 1]);
      if (s <= 0.0f) continue;
      const size_t nearest = (iv + (av >= 0.5f)) * stride + iu + (au >= 0.5f);
      m += s * (1.0f / 255.0f) * phi[static_cast<uint8_t>(obj.orientation[k] - orient[nearest])];
    }
    scores[i] = {m, n};
  }
}

size_t CpuLikelihood::modelEdgeCount(int object) const { return objects_.at(object)->x.size(); }

const EdgeImage& CpuLikelihood::cameraEdges() const { return camera_edges_; }

}  // namespace blort
