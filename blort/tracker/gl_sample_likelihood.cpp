#include "blort/tracker/gl_sample_likelihood.h"

#include <algorithm>
#include <optional>
#include <string>

#include "blort/core/error.h"

namespace blort {
namespace {

constexpr int kTableEntries = 256;  // distance codes and orientation-difference codes

gl::Program buildProgram(gl::Context& context) {
  try {
    return gl::Program(context.api(), {"gls_evaluate.comp.glsl"});
  } catch (const Error& e) {
    throw Error("likelihood backend gl-samples needs OpenGL 4.3 compute shaders (context: " +
                context.version() + "): " + e.what());
  }
}

}  // namespace

GlSampleLikelihood::GlSampleLikelihood(gl::Context& context, std::unique_ptr<CpuLikelihood> cpu)
    : context_(context), gl_(context.api()), cpu_(std::move(cpu)) {
  if (!cpu_) throw Error("GlSampleLikelihood needs a CpuLikelihood");
  std::optional<gl::ScopedCurrent> current;
  if (!context.isCurrent()) current.emplace(context);
  program_ = buildProgram(context);
  // Uniforms fixed for the likelihood's lifetime; the ROI follows each frame, the counts each
  // object.
  const Camera& camera = cpu_->camera();
  program_.set("u_image", Eigen::Vector2f(camera.width(), camera.height()));
  program_.set("u_fx", static_cast<float>(camera.fx()));
  program_.set("u_geometry_weight", cpu_->geometryEdgeWeight());
  program_.set("u_full_width_px", CpuLikelihood::fullWidthPx());
}

GlSampleLikelihood::~GlSampleLikelihood() {
  // GL names must be deleted with their context current.
  std::optional<gl::ScopedCurrent> current;
  if (!context_.isCurrent()) current.emplace(context_);
  objects_.clear();
  camera_ = {};
  tables_ = {};
  poses_ = {};
  scores_ = {};
  program_ = gl::Program();
}

void GlSampleLikelihood::upload(GrowingBuffer& target, const void* data, size_t bytes) {
  // Never a zero-sized store: an object without samples still binds a valid buffer.
  gl::ensureStorageBuffer(gl_, target.buffer, target.capacity, std::max<size_t>(bytes, 64));
  gl::uploadStorageBuffer(gl_, target.buffer, target.capacity, data, bytes);
}

int GlSampleLikelihood::addObject(const gl::MeshRenderer& renderer) {
  const int id = cpu_->addObject(renderer);
  objects_.resize(id + 1);
  return id;
}

void GlSampleLikelihood::setFrame(const cv::Mat& grey, cv::Rect roi) {
  cpu_->setFrame(grey, roi);
  const EdgeImage& edges = cpu_->cameraEdges();
  has_camera_edges_ = !edges.strength.empty() && edges.roi.area() > 0;
  if (!has_camera_edges_) return;
  program_.set("u_roi",
               Eigen::Vector4f(edges.roi.x, edges.roi.y, edges.roi.width, edges.roi.height));
  // Distance and orientation codes of a pixel in one word: the four bilinear taps are four
  // loads.
  camera_codes_.resize(static_cast<size_t>(edges.roi.area()));
  for (int y = 0; y < edges.roi.height; ++y) {
    const uint8_t* distance = edges.distance.ptr<uint8_t>(y);
    const uint8_t* orientation = edges.orientation.ptr<uint8_t>(y);
    uint32_t* out = camera_codes_.data() + static_cast<size_t>(y) * edges.roi.width;
    for (int x = 0; x < edges.roi.width; ++x)
      out[x] = distance[x] | (static_cast<uint32_t>(orientation[x]) << 8);
  }
  upload(camera_, camera_codes_.data(), camera_codes_.size() * sizeof(uint32_t));
}

void GlSampleLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                           const gl::ShadingOptions& shading) {
  cpu_->setRepresentative(object, camera_T_object, shading);
  cpu_->packObject(object, packed_);
  ObjectBuffers& buffers = objects_.at(object);
  buffers.sample_count = static_cast<int>(packed_.samples.size());
  buffers.candidate_count =
      static_cast<int>(packed_.candidates.size()) / CpuLikelihood::kCandidateVec4s;
  upload(buffers.samples, packed_.samples.data(), packed_.samples.size() * sizeof(Eigen::Vector4f));
  upload(buffers.candidates, packed_.candidates.data(),
         packed_.candidates.size() * sizeof(Eigen::Vector4f));
}

void GlSampleLikelihood::setCoarseness(double coarseness) {
  cpu_->setCoarseness(coarseness);
  tables_dirty_ = true;
}

void GlSampleLikelihood::uploadTables() {
  float tables[2 * kTableEntries];
  std::copy_n(cpu_->strengthOfDistance(), kTableEntries, tables);
  std::copy_n(edgeCorrelationTable(), kTableEntries, tables + kTableEntries);
  upload(tables_, tables, sizeof(tables));
  tables_dirty_ = false;
}

void GlSampleLikelihood::evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                                  std::vector<EdgeScore>& scores) {
  const ObjectBuffers& buffers = objects_.at(object);
  scores.assign(camera_T_object.size(), EdgeScore{});
  const bool geometry = cpu_->geometryEdgeWeight() > 0;
  const int candidates = geometry ? buffers.candidate_count : 0;
  if (camera_T_object.empty() || !has_camera_edges_ ||
      (buffers.sample_count == 0 && buffers.candidate_count == 0))
    return;
  if (tables_dirty_) uploadTables();
  const Camera& camera = cpu_->camera();
  const Eigen::Matrix3f K = camera.K().cast<float>();
  pose_rows_.resize(4 * camera_T_object.size());
  for (size_t i = 0; i < camera_T_object.size(); ++i) {
    Eigen::Matrix<float, 3, 4> KRt;
    KRt << K * camera_T_object[i].linear().cast<float>(),
        K * camera_T_object[i].translation().cast<float>();
    for (int r = 0; r < 3; ++r) pose_rows_[4 * i + r] = KRt.row(r).transpose();
    const Eigen::Vector3f eye = camera_T_object[i].inverse().translation().cast<float>();
    pose_rows_[4 * i + 3] = Eigen::Vector4f(eye.x(), eye.y(), eye.z(), 0.0f);
  }
  upload(poses_, pose_rows_.data(), pose_rows_.size() * sizeof(Eigen::Vector4f));
  const size_t score_bytes = 2 * sizeof(float) * camera_T_object.size();
  gl::ensureStorageBuffer(gl_, scores_.buffer, scores_.capacity, score_bytes);

  program_.set("u_samples", buffers.sample_count);
  program_.set("u_candidates", candidates);
  program_.use();
  const GLuint bound[] = {buffers.samples.buffer.id(), buffers.candidates.buffer.id(),
                          camera_.buffer.id(),         tables_.buffer.id(),
                          poses_.buffer.id(),          scores_.buffer.id()};
  for (GLuint b = 0; b < 6; ++b) gl_.BindBufferBase(GL_SHADER_STORAGE_BUFFER, b, bound[b]);
  gl_.DispatchCompute(static_cast<GLuint>(camera_T_object.size()), 1, 1);
  gl_.UseProgram(0);
  gl_.MemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  score_data_.resize(2 * camera_T_object.size());
  gl_.BindBuffer(GL_SHADER_STORAGE_BUFFER, scores_.buffer.id());
  gl_.GetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(score_bytes),
                       score_data_.data());
  gl_.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  for (size_t i = 0; i < camera_T_object.size(); ++i)
    scores[i] = {score_data_[2 * i], score_data_[2 * i + 1]};
  gl::checkGlError(gl_, "GlSampleLikelihood::evaluate");
}

}  // namespace blort
