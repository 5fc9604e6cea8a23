#include "blort/tracker/gl_sample_likelihood.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include "blort/core/error.h"

namespace blort {
namespace {

constexpr int kDistanceCodes = 256;  // entries of CpuLikelihood::strengthOfDistance
constexpr int kPoseRows = 4;         // vec4s per particle (gls_evaluate.comp.glsl's Poses)
// Geometry-edge samples per shader lane: a candidate edge is walked in pieces of about this
// many samples by several lanes, not whole by one (see pieceWorkItems).
constexpr double kSamplesPerPiece = 16;

/// The shader's geometry work items: per candidate (x = its index) pieces of its samples
/// (y = piece | pieces << 16), as many as its samples at the representative pose need
/// (with a margin for the particles that see it longer). A lane of the shader projects its
/// item's candidate in its particle's view and takes the piece's share of that view's samples,
/// so the samples are exactly those of CpuLikelihood, only split over lanes: one lane per
/// candidate left most lanes idle while a few long edges were walked.
void pieceWorkItems(const CpuLikelihood::PackedObject& packed, const Camera& camera,
                    const Isometry3d& camera_T_object, std::vector<Eigen::Vector2i>& items) {
  items.clear();
  const Eigen::Isometry3f T = camera_T_object.cast<float>();
  const int candidates =
      static_cast<int>(packed.candidates.size()) / CpuLikelihood::kCandidateVec4s;
  for (int c = 0; c < candidates; ++c) {
    const Eigen::Vector4f* v =
        &packed.candidates[static_cast<size_t>(c) * CpuLikelihood::kCandidateVec4s];
    const Eigen::Vector3f a = T * v[0].head<3>(), b = T * v[1].head<3>();
    double expected = 0;
    if (a.z() > 1e-4f && b.z() > 1e-4f) {
      const double length =
          (camera.project(a.cast<double>()) - camera.project(b.cast<double>())).norm();
      expected = length * (v[1].w() - v[0].w()) * v[4].w();
    }
    if (!std::isfinite(expected)) expected = 0;  // never a NaN into the int conversion below
    const int pieces =
        static_cast<int>(std::clamp(std::ceil(1.25 * expected / kSamplesPerPiece), 1.0, 1024.0));
    for (int piece = 0; piece < pieces; ++piece) items.emplace_back(c, piece | (pieces << 16));
  }
}

gl::Program buildProgram(gl::Context& context, std::string_view shader) {
  try {
    return gl::Program(context.api(), {shader});
  } catch (const Error& e) {
    throw Error("likelihood backend gl-samples needs OpenGL 4.3 compute shaders (context: " +
                context.version() + "): " + e.what());
  }
}

}  // namespace

GlSampleLikelihood::GlSampleLikelihood(gl::Context& context, std::unique_ptr<CpuLikelihood> cpu,
                                       StrengthPairsOn pairs_on)
    : context_(context),
      gl_(context.api()),
      cpu_(std::move(cpu)),
      pairs_on_cpu_(pairs_on == StrengthPairsOn::Cpu ||
                    (pairs_on == StrengthPairsOn::Auto && context.isSoftware())) {
  if (!cpu_) throw Error("GlSampleLikelihood needs a CpuLikelihood");
  std::optional<gl::ScopedCurrent> current;
  if (!context.isCurrent()) current.emplace(context);
  program_ = buildProgram(context, "gls_evaluate.comp.glsl");
  if (!pairs_on_cpu_) strength_program_ = buildProgram(context, "gls_strength.comp.glsl");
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
  distance_ = {};
  camera_taps_ = {};
  strengths_ = {};
  poses_ = {};
  scores_ = {};
  program_ = gl::Program();
  strength_program_ = gl::Program();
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
  // Per pixel two words (gls_evaluate.comp.glsl's CameraTaps): the strength pair, filled in per
  // coarseness by computeStrengthPairs, and the orientation codes of the four bilinear taps.
  // The distance codes are kept as they are, for the strength pairs.
  const int width = edges.roi.width, height = edges.roi.height;
  const size_t pixels = static_cast<size_t>(edges.roi.area());
  distance_bytes_.resize((pixels + 3) / 4 * 4);  // whole words for the strength pass
  taps_.resize(2 * pixels);
  for (int y = 0; y < height; ++y) {
    const uint8_t* orientation = edges.orientation.ptr<uint8_t>(y);
    // The last row and column pair with themselves: the shader never samples there, since a
    // sample needs a tap to its lower right.
    const uint8_t* below = edges.orientation.ptr<uint8_t>(std::min(y + 1, height - 1));
    uint32_t* taps = taps_.data() + 2 * static_cast<size_t>(y) * width;
    for (int x = 0; x < width; ++x) {
      const int right = std::min(x + 1, width - 1);
      taps[2 * x + 1] = orientation[x] | (static_cast<uint32_t>(orientation[right]) << 8) |
                        (static_cast<uint32_t>(below[x]) << 16) |
                        (static_cast<uint32_t>(below[right]) << 24);
    }
    std::copy_n(edges.distance.ptr<uint8_t>(y), width,
                distance_bytes_.data() + static_cast<size_t>(y) * width);
  }
  if (!pairs_on_cpu_) {  // the strength pass fills in the pairs on the GPU
    upload(distance_, distance_bytes_.data(), distance_bytes_.size());
    upload(camera_taps_, taps_.data(), taps_.size() * sizeof(uint32_t));
  }
  camera_pixels_ = static_cast<int>(pixels);
  pairs_stale_ = true;
}

void GlSampleLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                           const gl::ShadingOptions& shading) {
  cpu_->setRepresentative(object, camera_T_object, shading);
  cpu_->packObject(object, packed_);
  ObjectBuffers& buffers = objects_.at(object);
  buffers.sample_count = static_cast<int>(packed_.samples.size());
  pieceWorkItems(packed_, cpu_->camera(), camera_T_object, work_items_);
  buffers.work_item_count = static_cast<int>(work_items_.size());
  upload(buffers.samples, packed_.samples.data(), packed_.samples.size() * sizeof(Eigen::Vector4f));
  upload(buffers.candidates, packed_.candidates.data(),
         packed_.candidates.size() * sizeof(Eigen::Vector4f));
  upload(buffers.work_items, work_items_.data(), work_items_.size() * sizeof(Eigen::Vector2i));
}

void GlSampleLikelihood::setCoarseness(double coarseness) {
  cpu_->setCoarseness(coarseness);
  // The tracker sets the coarseness before every evaluation; the strength pass reruns only when
  // it changes.
  if (coarseness == coarseness_) return;
  coarseness_ = coarseness;
  strengths_dirty_ = true;
  pairs_stale_ = true;
}

void GlSampleLikelihood::uploadStrengths() {
  upload(strengths_, cpu_->strengthOfDistance(), kDistanceCodes * sizeof(float));
  strengths_dirty_ = false;
}

namespace {

/// gls_strength.comp.glsl's strength16: a strength in [0, 1] as 16-bit fixed point.
uint32_t strength16(float strength) {
  return static_cast<uint32_t>(std::clamp(strength, 0.0f, 1.0f) * 65535.0f + 0.5f);
}

}  // namespace

void GlSampleLikelihood::computeStrengthPairs() {
  const size_t pixels = static_cast<size_t>(camera_pixels_);
  if (pairs_on_cpu_) {  // the same words as gls_strength.comp.glsl
    const float* strength = cpu_->strengthOfDistance();
    for (size_t i = 0; i < pixels; ++i) {
      const uint32_t right = i + 1 < pixels ? strength16(strength[distance_bytes_[i + 1]]) : 0;
      taps_[2 * i] = strength16(strength[distance_bytes_[i]]) | (right << 16);
    }
    // The whole interleaved buffer goes up, the frame's orientation quads with it (two or
    // three times per frame, ~0.5 MB for the bench box's ROI): the price of keeping a sample's
    // top taps and their orientations in one read, which measured faster than separate buffers.
    upload(camera_taps_, taps_.data(), taps_.size() * sizeof(uint32_t));
  } else {
    if (strengths_dirty_) uploadStrengths();
    strength_program_.set("u_pixels", camera_pixels_);
    strength_program_.use();
    const GLuint bound[] = {distance_.buffer.id(), strengths_.buffer.id(),
                            camera_taps_.buffer.id()};
    for (GLuint b = 0; b < 3; ++b) gl_.BindBufferBase(GL_SHADER_STORAGE_BUFFER, b, bound[b]);
    gl_.DispatchCompute(static_cast<GLuint>((pixels + 1023) / 1024), 1, 1);  // 4 px per lane
    gl_.MemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  pairs_stale_ = false;
}

void GlSampleLikelihood::evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                                  std::vector<EdgeScore>& scores) {
  const ObjectBuffers& buffers = objects_.at(object);
  scores.assign(camera_T_object.size(), EdgeScore{});
  const bool geometry = cpu_->geometryEdgeWeight() > 0;
  const int work_items = geometry ? buffers.work_item_count : 0;
  if (camera_T_object.empty() || !has_camera_edges_ ||
      (buffers.sample_count == 0 && buffers.work_item_count == 0))
    return;
  if (pairs_stale_) computeStrengthPairs();
  const Camera& camera = cpu_->camera();
  const Eigen::Matrix3f K = camera.K().cast<float>();
  pose_rows_.resize(kPoseRows * camera_T_object.size());
  for (size_t i = 0; i < camera_T_object.size(); ++i) {
    Eigen::Matrix<float, 3, 4> KRt;
    KRt << K * camera_T_object[i].linear().cast<float>(),
        K * camera_T_object[i].translation().cast<float>();
    Eigen::Vector4f* rows = &pose_rows_[kPoseRows * i];
    for (int r = 0; r < 3; ++r) rows[r] = KRt.row(r).transpose();
    const Eigen::Vector3f eye = camera_T_object[i].inverse().translation().cast<float>();
    rows[3] = Eigen::Vector4f(eye.x(), eye.y(), eye.z(), 0.0f);
  }
  upload(poses_, pose_rows_.data(), pose_rows_.size() * sizeof(Eigen::Vector4f));
  const size_t score_bytes = 2 * sizeof(float) * camera_T_object.size();
  gl::ensureStorageBuffer(gl_, scores_.buffer, scores_.capacity, score_bytes);

  program_.set("u_samples", buffers.sample_count);
  program_.set("u_work_items", work_items);
  program_.use();
  const GLuint bound[] = {buffers.samples.buffer.id(), buffers.candidates.buffer.id(),
                          camera_taps_.buffer.id(),    poses_.buffer.id(),
                          scores_.buffer.id(),         buffers.work_items.buffer.id()};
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
