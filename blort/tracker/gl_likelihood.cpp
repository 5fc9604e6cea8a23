#include "blort/tracker/gl_likelihood.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "blort/core/error.h"
#include "blort/gl/mesh_corners.h"
#include "blort/gl/program.h"

namespace blort {
namespace {

using gl::Api;
using gl::buildCorners;
using gl::Corner;
using gl::faceSlots;

constexpr int kMaxTaps = 33;       // Gaussian taps gll_blur.frag.glsl accepts (sigma up to 4)
constexpr int kMaxReach = 32;      // spreading reach the separable passes are meant for
constexpr int kReduceGroup = 256;  // local size of gll_reduce.comp.glsl

/// Gaussian taps exactly as cv::GaussianBlur builds them for float images
/// (ksize = round(8 sigma + 1) | 1, double precision, normalised, then cast to float).
std::vector<float> gaussianKernel(double sigma) {
  if (sigma <= 0) return {1.0f};
  const int n = static_cast<int>(std::lround(sigma * 8 + 1)) | 1;
  if (n > kMaxTaps)
    throw Error("GlLikelihood: gaussian_sigma " + std::to_string(sigma) + " is too large (max 4)");
  std::vector<double> taps(n);
  const double scale = -0.5 / (sigma * sigma);
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double x = i - (n - 1) * 0.5;
    taps[i] = std::exp(scale * x * x);
    sum += taps[i];
  }
  std::vector<float> kernel(n);
  for (int i = 0; i < n; ++i) kernel[i] = static_cast<float>(taps[i] * (1.0 / sum));
  return kernel;
}

/// Pixels over which camera edges keep orientation and distance (all coarseness levels).
int spreadReach(const EdgeParams& params) {
  const int reach = std::max({params.spread_levels, params.coarse_spread_levels, 0});
  if (reach > kMaxReach)
    throw Error("GlLikelihood: spread levels above " + std::to_string(kMaxReach) +
                " are not supported");
  return reach;
}

/// The CPU chain's padding around an ROI (blort/imgproc/edges.cpp), reproduced so the shader
/// chain sees the same pixels and the same BORDER_REFLECT_101 borders.
int chainBorder(const EdgeParams& params) {
  return static_cast<int>(std::ceil(3 * params.gaussian_sigma)) + 2;
}

/// Standard perspective depth coefficients: clip z = a * z + b for camera depth z in [near, far].
Eigen::Vector2f depthCoefficients(double near_m, double far_m) {
  return Eigen::Vector2f(static_cast<float>((far_m + near_m) / (far_m - near_m)),
                         static_cast<float>(-2.0 * far_m * near_m / (far_m - near_m)));
}

Eigen::Vector4f intrinsics(const Camera& camera) {
  return Eigen::Vector4f(static_cast<float>(camera.fx()), static_cast<float>(camera.fy()),
                         static_cast<float>(camera.cx()), static_cast<float>(camera.cy()));
}

void setInts(const Api& api, const gl::Program& program, const char* name, int x, int y) {
  api.ProgramUniform2i(program.id(), program.location(name), x, y);
}

void setRect(const Api& api, const gl::Program& program, const char* name, cv::Rect r) {
  api.ProgramUniform4i(program.id(), program.location(name), r.x, r.y, r.width, r.height);
}

void setFloats(const Api& api, const gl::Program& program, const char* name,
               const std::vector<float>& values) {
  api.ProgramUniform1fv(program.id(), program.location(name), static_cast<GLsizei>(values.size()),
                        values.data());
}

/// Immutable single-level texture with nearest sampling (every pass uses texelFetch).
gl::Texture nearestTexture(const Api& api, GLenum format, cv::Size size) {
  gl::Texture texture(api);
  api.BindTexture(GL_TEXTURE_2D, texture.id());
  api.TexStorage2D(GL_TEXTURE_2D, 1, format, size.width, size.height);
  api.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  api.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  api.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  api.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  api.BindTexture(GL_TEXTURE_2D, 0);
  return texture;
}

/// A texture with a framebuffer rendering into it: the output of one pass. Optionally with a
/// depth buffer (mesh renders).
struct Target {
  gl::Texture texture;
  gl::Renderbuffer depth;
  gl::Framebuffer fbo;
  cv::Size size{0, 0};

  /// (Re)allocates when `needed` exceeds the current size, growing to the larger of both in
  /// each dimension, so alternating shapes settle after a few frames.
  void ensure(const Api& api, GLenum format, cv::Size needed, bool with_depth,
              GLenum depth_format = GL_DEPTH_COMPONENT32F) {
    if (needed.width <= size.width && needed.height <= size.height && texture) return;
    size = cv::Size(std::max(needed.width, size.width), std::max(needed.height, size.height));
    texture = nearestTexture(api, format, size);
    fbo = gl::Framebuffer(api);
    api.BindFramebuffer(GL_FRAMEBUFFER, fbo.id());
    api.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, texture.id(), 0);
    if (with_depth) {
      depth = gl::Renderbuffer(api);
      api.BindRenderbuffer(GL_RENDERBUFFER, depth.id());
      api.RenderbufferStorage(GL_RENDERBUFFER, depth_format, size.width, size.height);
      api.BindRenderbuffer(GL_RENDERBUFFER, 0);
      api.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth.id());
    }
    const GLenum status = api.CheckFramebufferStatus(GL_FRAMEBUFFER);
    api.BindFramebuffer(GL_FRAMEBUFFER, 0);
    if (status != GL_FRAMEBUFFER_COMPLETE)
      throw Error("GlLikelihood: framebuffer incomplete (status 0x" + cv::format("%x", status) +
                  ") at " + std::to_string(size.width) + "x" + std::to_string(size.height));
  }
};

void bindTexture(const Api& api, int unit, GLuint texture) {
  api.ActiveTexture(GL_TEXTURE0 + unit);
  api.BindTexture(GL_TEXTURE_2D, texture);
}

/// Tile grid of one draw: `count` tiles of `tile` pixels in `columns` x `rows`.
struct AtlasLayout {
  int first = 0, count = 0, columns = 1, rows = 1;
  cv::Size tile;
  cv::Size size() const { return cv::Size(columns * tile.width, rows * tile.height); }
};

}  // namespace

/// Per object: GPU copy of the mesh for both passes, and the edge texture of the current frame.
struct GlLikelihood::Object {
  const gl::MeshRenderer* renderer = nullptr;
  gl::VertexArray vao;
  gl::Buffer vertices;
  GLsizei corner_count = 0;
  gl::Buffer face_flags;                 // SSBO, one uint per face slot
  std::vector<uint32_t> uploaded_flags;  // what face_flags holds
  gl::Texture texture;
  cv::Mat texture_source;  // the Mat uploaded; holding it keeps its buffer (and address) alive
  bool has_texture = false;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // bounding sphere, object frame
  double radius = 0;

  // Representative view of the current frame (paper §4.1).
  bool valid = false;
  double scale = 1;
  std::optional<Camera> working;  // camera the edge texture and the particle tiles live in
  Isometry3d representative = Isometry3d::Identity();
  cv::Rect roi;  // edge texture region, working pixels
  Target edges;  // RGBA32F (orientation or -1, depth, dx, dy)
};

/// All GL resources and the passes of the backend.
struct GlLikelihood::Impl {
  Impl(gl::Context& context, const Camera& camera, const EdgeParams& camera_chain,
       const EdgeParams& model_chain, const GlLikelihoodOptions& options);

  const Api& gl;
  bool software;
  Camera camera;
  EdgeParams camera_params, model_params;
  GlLikelihoodOptions options;
  AtlasReduction reduction;
  std::vector<float> camera_kernel, model_kernel;
  int reach;                    // camera edge spreading reach (px)
  float levels = 0, decay = 1;  // spreading of the current coarseness (setCoarseness)

  gl::Program blur, blur_bgr8, sobel, nms, spread_h, spread_v, camera_strength, attach, view,
      particles, reduce;
  gl::VertexArray empty_vao;

  // Image chain scratch (full camera size; a pass uses the top-left part).
  gl::Texture frame;  // R32F grey of the padded camera ROI
  Target blur_rows, smooth, gradient, thin, spread_rows;
  Target camera_distance;       // RG32F (distance px or -1, orientation) over camera_roi
  Target camera_edges;          // RG32F (strength, orientation), full image, 0 outside camera_roi
  bool camera_dirty = true;     // camera_edges lags behind the frame or the coarseness
  bool view_corrected = false;  // the particle pass turns edge orientations into each view
  cv::Rect camera_roi;          // empty: no camera edges
  cv::Rect strength_roi;        // region of camera_edges the last strength pass wrote (rest is 0)

  // Representative render target: colour RGBA8 (attachment 0) and metric depth R32F (1).
  Target view_colour;
  gl::Texture view_depth;

  std::vector<std::unique_ptr<Object>> objects;

  // Particle pass, persistent between evaluate() calls.
  gl::Buffer pose_buffer, score_buffer;
  size_t pose_capacity = 0, score_capacity = 0;
  Target atlas_u8, atlas_f32;  // RG8 for Readback, RG32F for Compute, each with depth
  std::vector<float> pose_data, score_data;
  std::vector<int> drawn;  // particle index of each drawn instance
  std::vector<AtlasLayout> batches;
  std::vector<uint8_t> readback;
  std::vector<uint32_t> sum_m, sum_n;

  void allocateImageTargets();
  void bindSamplerUnits();
  Object& object(int id) const;
  void runPass(const gl::Program& program, const Target& target, cv::Size size) const;
  void extractThinEdges(const gl::Program& first_blur, GLuint source, cv::Size padded,
                        cv::Point roi_offset, cv::Size roi_size, const std::vector<float>& kernel,
                        float threshold);
  void spreadCameraEdges();
  void setCoarseness(double coarseness);
  void updateCameraStrength();
  void syncTexture(Object& obj);
  void updateFaceFlags(Object& obj, const gl::ShadingOptions& shading);
  void renderView(const Object& obj, const Isometry3d& pose, const gl::ShadingOptions& shading);
  double chooseScale(cv::Rect full_bounds) const;
  cv::Rect collectDrawn(const Object& obj, const std::vector<Isometry3d>& poses,
                        Eigen::Vector2f& depth);
  void planBatches(cv::Size tile);
  void drawBatch(const Object& obj, const AtlasLayout& layout, cv::Rect region,
                 const Eigen::Vector2f& depth, Target& atlas);
  void reduceByReadback(const AtlasLayout& layout, std::vector<EdgeScore>& scores);
  void reduceByCompute(const AtlasLayout& layout, const Target& atlas);
  void restoreState() const;
};

GlLikelihood::Impl::Impl(gl::Context& context, const Camera& cam, const EdgeParams& camera_chain,
                         const EdgeParams& model_chain, const GlLikelihoodOptions& opts)
    : gl(context.api()),
      software(context.isSoftware()),
      camera(cam),
      camera_params(camera_chain),
      model_params(model_chain),
      options(opts),
      reduction(opts.reduction),
      camera_kernel(gaussianKernel(camera_chain.gaussian_sigma)),
      model_kernel(gaussianKernel(model_chain.gaussian_sigma)),
      reach(spreadReach(camera_chain)),
      blur(gl, {"gll_quad.vert.glsl", "gll_blur.frag.glsl"}),
      blur_bgr8(gl, {"gll_quad.vert.glsl", "gll_blur.frag.glsl"}, "#define GREY_FROM_BGR8\n"),
      sobel(gl, {"gll_quad.vert.glsl", "gll_sobel.frag.glsl"}),
      nms(gl, {"gll_quad.vert.glsl", "gll_nms.frag.glsl"}),
      spread_h(gl, {"gll_quad.vert.glsl", "gll_spread_h.frag.glsl"}),
      spread_v(gl, {"gll_quad.vert.glsl", "gll_spread_v.frag.glsl"}),
      camera_strength(gl, {"gll_quad.vert.glsl", "gll_camera_strength.frag.glsl"}),
      attach(gl, {"gll_quad.vert.glsl", "gll_attach.frag.glsl"}),
      view(gl, {"gll_view.vert.glsl", "mesh.frag.glsl"}, "#define NO_FACE_ID_OUTPUT\n"),
      particles(gl, {"gll_particles.vert.glsl", "gll_particles.frag.glsl"}),
      reduce(gl, {"gll_reduce.comp.glsl"}),
      empty_vao(gl) {
  if (options.max_tile_px < 8) throw Error("GlLikelihood: max_tile_px must be >= 8");
  if (!(options.scale >= 0 && options.scale <= 1))
    throw Error("GlLikelihood: scale must be 0 (automatic) or in (0, 1]");
  if (options.max_atlas_px < options.max_tile_px)
    throw Error("GlLikelihood: max_atlas_px must be >= max_tile_px");
  if (reduction == AtlasReduction::Auto)
    reduction = software ? AtlasReduction::Readback : AtlasReduction::Compute;
  setCoarseness(0.0);
  allocateImageTargets();
  bindSamplerUnits();
  checkGlError(gl, "GlLikelihood setup");
}

// Everything per frame lives in persistent full-image textures: frames never allocate.
void GlLikelihood::Impl::allocateImageTargets() {
  const cv::Size full(camera.width(), camera.height());
  frame = nearestTexture(gl, GL_R32F, full);
  blur_rows.ensure(gl, GL_R32F, full, false);
  smooth.ensure(gl, GL_R32F, full, false);
  gradient.ensure(gl, GL_RG32F, full, false);
  thin.ensure(gl, GL_R32F, full, false);
  spread_rows.ensure(gl, GL_RG32F, full, false);
  camera_distance.ensure(gl, GL_RG32F, full, false);
  camera_edges.ensure(gl, GL_RG32F, full, false);
  // Texture storage starts undefined; updateCameraStrength relies on zeros outside its ROI.
  gl.BindFramebuffer(GL_FRAMEBUFFER, camera_edges.fbo.id());
  const GLfloat none[] = {0, 0, 0, 0};
  gl.ClearBufferfv(GL_COLOR, 0, none);
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);

  // The representative view never exceeds the (working <= full) image.
  view_colour.ensure(gl, GL_RGBA8, full, true);
  view_depth = nearestTexture(gl, GL_R32F, full);
  gl.BindFramebuffer(GL_FRAMEBUFFER, view_colour.fbo.id());
  gl.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, view_depth.id(), 0);
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

// Each program samples from fixed texture units.
void GlLikelihood::Impl::bindSamplerUnits() {
  for (const gl::Program* p : {&blur, &blur_bgr8, &sobel}) p->set("u_source", 0);
  spread_h.set("u_thin", 0);
  spread_v.set("u_rows", 0);
  nms.set("u_gradient", 0);
  attach.set("u_thin", 0);
  attach.set("u_depth", 1);
  view.set("u_texture", 0);
  particles.set("u_model", 0);
  particles.set("u_camera", 1);
  camera_strength.set("u_distance", 0);
  reduce.set("u_atlas", 0);
}

GlLikelihood::Object& GlLikelihood::Impl::object(int id) const {
  if (id < 0 || id >= static_cast<int>(objects.size()))
    throw Error("GlLikelihood: no object with id " + std::to_string(id));
  return *objects[id];
}

void GlLikelihood::Impl::runPass(const gl::Program& program, const Target& target,
                                 cv::Size size) const {
  gl.BindFramebuffer(GL_FRAMEBUFFER, target.fbo.id());
  gl.Viewport(0, 0, size.width, size.height);
  program.use();
  gl.BindVertexArray(empty_vao.id());
  gl.DrawArrays(GL_TRIANGLES, 0, 3);
}

void GlLikelihood::Impl::restoreState() const {
  gl.BindVertexArray(0);
  gl.UseProgram(0);
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
  gl.Disable(GL_DEPTH_TEST);
  gl.Disable(GL_CULL_FACE);
  for (int i = 0; i < 4; ++i) gl.Disable(GL_CLIP_DISTANCE0 + i);
  gl.ActiveTexture(GL_TEXTURE0);
}

// Grey -> Gaussian (rows, then columns) -> Sobel -> NMS. The source holds the padded region at
// texel (0,0); the thin edges land in `thin` in ROI coordinates.
void GlLikelihood::Impl::extractThinEdges(const gl::Program& first_blur, GLuint source,
                                          cv::Size padded, cv::Point roi_offset, cv::Size roi_size,
                                          const std::vector<float>& kernel, float threshold) {
  const int radius = static_cast<int>(kernel.size()) / 2;
  for (const gl::Program* p : {&first_blur, static_cast<const gl::Program*>(&blur)}) {
    setInts(gl, *p, "u_size", padded.width, padded.height);
    p->set("u_radius", radius);
    setFloats(gl, *p, "u_kernel", kernel);
  }
  gl.Disable(GL_DEPTH_TEST);
  gl.Disable(GL_CULL_FACE);
  gl.Disable(GL_BLEND);
  gl.Disable(GL_SCISSOR_TEST);
  setInts(gl, first_blur, "u_axis", 1, 0);
  bindTexture(gl, 0, source);
  runPass(first_blur, blur_rows, padded);
  setInts(gl, blur, "u_axis", 0, 1);
  bindTexture(gl, 0, blur_rows.texture.id());
  runPass(blur, smooth, padded);
  setInts(gl, sobel, "u_size", padded.width, padded.height);
  bindTexture(gl, 0, smooth.texture.id());
  runPass(sobel, gradient, padded);
  setInts(gl, nms, "u_offset", roi_offset.x, roi_offset.y);
  setInts(gl, nms, "u_padded", padded.width, padded.height);
  nms.set("u_threshold", threshold);
  bindTexture(gl, 0, gradient.texture.id());
  runPass(nms, thin, roi_size);
}

// Distance-limited spreading in two separable passes (rows, then columns) that find the
// Euclidean-nearest thin edge pixel; its distance is then measured like the CPU chain's.
void GlLikelihood::Impl::spreadCameraEdges() {
  const cv::Size size = camera_roi.size();
  setInts(gl, spread_h, "u_size", size.width, size.height);
  spread_h.set("u_reach", reach);
  bindTexture(gl, 0, thin.texture.id());
  runPass(spread_h, spread_rows, size);
  setInts(gl, spread_v, "u_size", size.width, size.height);
  spread_v.set("u_reach", reach);
  bindTexture(gl, 0, spread_rows.texture.id());
  runPass(spread_v, camera_distance, size);
  camera_dirty = true;
}

// Strength for the current coarseness into the full-image texture the particle pass samples
// (cleared outside the ROI, so that pass needs no ROI test).
void GlLikelihood::Impl::updateCameraStrength() {
  if (!camera_dirty) return;
  gl.BindFramebuffer(GL_FRAMEBUFFER, camera_edges.fbo.id());
  // Only the region written last time can hold strength; clearing just that keeps the rest 0.
  if (strength_roi.area() > 0 && strength_roi != camera_roi) {
    const GLfloat none[] = {0, 0, 0, 0};
    gl.Enable(GL_SCISSOR_TEST);
    gl.Scissor(strength_roi.x, strength_roi.y, strength_roi.width, strength_roi.height);
    gl.ClearBufferfv(GL_COLOR, 0, none);
    gl.Disable(GL_SCISSOR_TEST);
  }
  strength_roi = camera_roi;
  if (camera_roi.area() > 0) {
    gl.Viewport(camera_roi.x, camera_roi.y, camera_roi.width, camera_roi.height);
    setInts(gl, camera_strength, "u_roi_origin", camera_roi.x, camera_roi.y);
    camera_strength.set("u_levels", levels);
    camera_strength.set("u_decay", decay);
    camera_strength.use();
    bindTexture(gl, 0, camera_distance.texture.id());
    gl.BindVertexArray(empty_vao.id());
    gl.DrawArrays(GL_TRIANGLES, 0, 3);
  }
  restoreState();
  camera_dirty = false;
}

// The CPU backend's schedule: levels and decay interpolate from the finest (0) to the coarsest
// (1) spreading of EdgeParams.
void GlLikelihood::Impl::setCoarseness(double coarseness) {
  const double t = std::clamp(coarseness, 0.0, 1.0);
  const EdgeParams& p = camera_params;
  const bool coarse = p.coarse_spread_levels > 0;
  const auto new_levels = static_cast<float>(
      coarse ? p.spread_levels + t * (p.coarse_spread_levels - p.spread_levels) : p.spread_levels);
  const auto new_decay = static_cast<float>(
      coarse ? p.spread_decay + t * (p.coarse_spread_decay - p.spread_decay) : p.spread_decay);
  // The tracker sets the coarseness before every evaluation; most calls of a frame (mean,
  // refinement, final score) repeat the finest one, and rewriting the strength texture each
  // time was a full-image clear plus an ROI pass per draw.
  if (new_levels == levels && new_decay == decay) return;
  levels = new_levels;
  decay = new_decay;
  camera_dirty = true;
}

// MeshRenderer::setTexture stores a fresh clone of the new texture; since we hold the Mat we
// uploaded, its buffer cannot be reused, so a different data pointer means a new texture.
void GlLikelihood::Impl::syncTexture(Object& obj) {
  const cv::Mat& source = obj.renderer->mesh().texture;
  if (obj.texture && source.data == obj.texture_source.data) return;
  obj.texture_source = source;
  obj.has_texture = !source.empty();
  cv::Mat bgr = source.empty() ? cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(255)) : source;
  if (bgr.depth() != CV_8U) throw Error("GlLikelihood: mesh texture must be 8-bit");
  if (bgr.channels() == 1) cv::cvtColor(bgr, bgr, cv::COLOR_GRAY2BGR);
  if (bgr.channels() == 4) cv::cvtColor(bgr, bgr, cv::COLOR_BGRA2BGR);
  if (!bgr.isContinuous()) bgr = bgr.clone();
  // Same storage and filtering as MeshRenderer, so both render the same colours.
  obj.texture = gl::uploadMeshTexture(gl, bgr);
}

void GlLikelihood::Impl::updateFaceFlags(Object& obj, const gl::ShadingOptions& shading) {
  const Mesh& mesh = obj.renderer->mesh();
  if (!shading.use_texture.empty() && shading.use_texture.size() != mesh.faceCount())
    throw Error("ShadingOptions::use_texture has " + std::to_string(shading.use_texture.size()) +
                " entries, mesh '" + mesh.name + "' has " + std::to_string(mesh.faceCount()) +
                " faces");
  std::vector<uint32_t> flags(obj.uploaded_flags.size(), 0);
  if (obj.has_texture) {
    const std::vector<bool>& source =
        shading.use_texture.empty() ? mesh.face_textured : shading.use_texture;
    for (size_t f = 0; f < source.size() && f < flags.size(); ++f) flags[f] = source[f] ? 1 : 0;
  }
  if (flags == obj.uploaded_flags) return;
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, obj.face_flags.id());
  gl.BufferSubData(GL_SHADER_STORAGE_BUFFER, 0,
                   static_cast<GLsizeiptr>(flags.size() * sizeof(uint32_t)), flags.data());
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  obj.uploaded_flags = std::move(flags);
}

void GlLikelihood::Impl::renderView(const Object& obj, const Isometry3d& pose,
                                    const gl::ShadingOptions& shading) {
  const cv::Size size = obj.roi.size();
  const double centre_z = (pose * obj.centre).z(), radius = 1.01 * obj.radius + 1e-6;
  const double far_m = std::max(centre_z + radius, 1e-5);
  const double near_m = std::max(centre_z - radius, far_m * 1e-4);

  gl.BindFramebuffer(GL_FRAMEBUFFER, view_colour.fbo.id());
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
  gl.DrawBuffers(2, buffers);
  gl.Viewport(0, 0, size.width, size.height);
  gl.Disable(GL_SCISSOR_TEST);
  gl.Disable(GL_BLEND);
  gl.ColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  gl.DepthMask(GL_TRUE);
  const GLfloat black[] = {0, 0, 0, 0}, far_depth = 1.0f;
  gl.ClearBufferfv(GL_COLOR, 0, black);
  gl.ClearBufferfv(GL_COLOR, 1, black);
  gl.ClearBufferfv(GL_DEPTH, 0, &far_depth);
  gl.Enable(GL_DEPTH_TEST);
  gl.DepthFunc(GL_LESS);
  gl.Enable(GL_CULL_FACE);
  gl.CullFace(GL_BACK);
  // Window coordinates grow with image u and v (no flip), which turns the mesh's
  // counter-clockwise-from-outside triangles clockwise on screen.
  gl.FrontFace(GL_CW);

  const Eigen::Vector3f light = shading.light_direction.norm() > 0
                                    ? Eigen::Vector3f(shading.light_direction.normalized())
                                    : Eigen::Vector3f(0, 0, -1);
  const Camera& cam = *obj.working;
  view.set("u_camera_T_object", Eigen::Matrix4f(pose.matrix().cast<float>()));
  view.set("u_intrinsics", intrinsics(cam));
  view.set("u_origin", Eigen::Vector2f(obj.roi.x, obj.roi.y));
  view.set("u_viewport", Eigen::Vector2f(size.width, size.height));
  view.set("u_depth", depthCoefficients(near_m, far_m));
  view.set("u_light", light);
  view.set("u_ambient", shading.ambient);
  view.set("u_light_textured", shading.light_textured);
  view.use();
  bindTexture(gl, 0, obj.texture.id());
  gl.BindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, obj.face_flags.id());
  gl.BindVertexArray(obj.vao.id());
  gl.DrawArrays(GL_TRIANGLES, 0, obj.corner_count);
  restoreState();
}

// Tiles stay near options.max_tile_px: larger projections are evaluated in a scaled-down camera
// (1/32 steps, so the scale is stable from frame to frame). 10% slack covers the particles.
double GlLikelihood::Impl::chooseScale(cv::Rect full_bounds) const {
  if (options.scale > 0) return std::min(options.scale, 1.0);
  const double extent = 1.1 * std::max(full_bounds.width, full_bounds.height);
  if (extent <= options.max_tile_px) return 1.0;
  return std::max(1.0 / 32, std::floor(32.0 * options.max_tile_px / extent) / 32.0);
}

// Particles with a finite pose whose projection meets the image, in `drawn`, their poses in
// pose_data; returns the union of their bounds (working pixels) and sets the depth mapping.
cv::Rect GlLikelihood::Impl::collectDrawn(const Object& obj, const std::vector<Isometry3d>& poses,
                                          Eigen::Vector2f& depth) {
  const Mesh& mesh = obj.renderer->mesh();
  drawn.clear();
  pose_data.clear();
  cv::Rect region;
  double near_m = INFINITY, far_m = 0;
  const double radius = 1.01 * obj.radius + 1e-6;
  for (size_t i = 0; i < poses.size(); ++i) {
    const Isometry3d& pose = poses[i];
    if (!pose.matrix().allFinite()) continue;
    const cv::Rect bounds = gl::MeshRenderer::projectedBounds(mesh, *obj.working, pose, 0);
    if (bounds.area() <= 0) continue;
    region = region.area() > 0 ? (region | bounds) : bounds;
    const double centre_z = (pose * obj.centre).z();
    near_m = std::min(near_m, centre_z - radius);
    far_m = std::max(far_m, centre_z + radius);
    drawn.push_back(static_cast<int>(i));
    const Eigen::Matrix4f m = pose.matrix().cast<float>();
    pose_data.insert(pose_data.end(), m.data(), m.data() + 16);
  }
  // Geometry closer than far/20 is clipped: only particles reaching almost into the camera lose
  // part of their view, and the 16-bit z-buffer keeps its precision.
  near_m = std::max(near_m, far_m * 0.05);
  depth = depthCoefficients(near_m, std::max(far_m, near_m * 1.001));
  return region;
}

// One draw per batch; a batch is as many tiles as fit the atlas limit (usually all particles).
// Columns are chosen so the atlas is roughly square.
void GlLikelihood::Impl::planBatches(cv::Size tile) {
  const int max_columns = std::max(1, options.max_atlas_px / tile.width);
  const int max_rows = std::max(1, options.max_atlas_px / tile.height);
  const int per_batch = max_columns * max_rows;
  batches.clear();
  const int total = static_cast<int>(drawn.size());
  for (int first = 0; first < total; first += per_batch) {
    AtlasLayout layout;
    layout.first = first;
    layout.count = std::min(per_batch, total - first);
    layout.tile = tile;
    const double square = std::sqrt(double(layout.count) * tile.height / tile.width);
    layout.columns = std::clamp(static_cast<int>(std::ceil(square)), 1, max_columns);
    layout.rows = (layout.count + layout.columns - 1) / layout.columns;
    if (layout.rows > max_rows) {
      layout.rows = max_rows;
      layout.columns = (layout.count + max_rows - 1) / max_rows;
    }
    batches.push_back(layout);
  }
}

void GlLikelihood::Impl::drawBatch(const Object& obj, const AtlasLayout& layout, cv::Rect region,
                                   const Eigen::Vector2f& depth, Target& atlas) {
  const cv::Size size = layout.size();
  // 16-bit depth halves the z-buffer traffic that dominates llvmpipe after the fragment shader;
  // near >= far / 20 (collectDrawn) keeps its resolution far below a millimetre.
  atlas.ensure(gl, &atlas == &atlas_u8 ? GL_RG8 : GL_RG32F, size, true, GL_DEPTH_COMPONENT16);
  gl.BindFramebuffer(GL_FRAMEBUFFER, atlas.fbo.id());
  gl.Viewport(0, 0, size.width, size.height);
  gl.Disable(GL_SCISSOR_TEST);
  gl.Disable(GL_BLEND);
  gl.ColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  gl.DepthMask(GL_TRUE);
  // Clear only the tiles in use: the atlas keeps the largest size ever needed, and clears
  // ignore the viewport.
  const GLfloat zero[] = {0, 0, 0, 0}, far_depth = 1.0f;
  gl.Enable(GL_SCISSOR_TEST);
  gl.Scissor(0, 0, size.width, size.height);
  gl.ClearBufferfv(GL_COLOR, 0, zero);
  gl.ClearBufferfv(GL_DEPTH, 0, &far_depth);
  gl.Disable(GL_SCISSOR_TEST);
  // The z-buffer resolves self-occlusion within each tile; culling matches the reference's
  // back-face culling for open meshes.
  gl.Enable(GL_DEPTH_TEST);
  gl.DepthFunc(GL_LESS);
  gl.Enable(GL_CULL_FACE);
  gl.CullFace(GL_BACK);
  gl.FrontFace(GL_CW);
  for (int i = 0; i < 4; ++i) gl.Enable(GL_CLIP_DISTANCE0 + i);

  const Camera& cam = *obj.working;
  Eigen::Matrix4d representative = Eigen::Matrix4d::Identity();
  representative.topLeftCorner<3, 3>() = cam.K();
  representative = representative * obj.representative.matrix();
  particles.set("u_first", layout.first);
  particles.set("u_columns", layout.columns);
  setInts(gl, particles, "u_tile", layout.tile.width, layout.tile.height);
  particles.set("u_viewport", Eigen::Vector2f(size.width, size.height));
  particles.set("u_intrinsics", intrinsics(cam));
  particles.set("u_origin", Eigen::Vector2f(region.x, region.y));
  setInts(gl, particles, "u_region", region.x, region.y);
  particles.set("u_depth", depth);
  particles.set("u_representative", Eigen::Matrix4f(representative.cast<float>()));
  setRect(gl, particles, "u_model_roi", obj.roi);
  setInts(gl, particles, "u_image", camera.width(), camera.height());
  particles.set("u_inv_scale", static_cast<float>(1.0 / obj.scale));
  particles.set("u_view_corrected", view_corrected ? 1 : 0);
  particles.set("u_bias",
                Eigen::Vector2f(EdgeVisibilityBias::kAbsoluteM, EdgeVisibilityBias::kRelative));
  particles.use();
  bindTexture(gl, 0, obj.edges.texture.id());
  bindTexture(gl, 1, camera_edges.texture.id());
  gl.BindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, pose_buffer.id());
  gl.BindVertexArray(obj.vao.id());
  gl.DrawArraysInstanced(GL_TRIANGLES, 0, obj.corner_count, layout.count);
  restoreState();
}

// Software rasterisers: reading the 8-bit atlas and summing on the CPU beats a compute pass.
// Runs single-threaded so it does not compete with llvmpipe's own threads.
void GlLikelihood::Impl::reduceByReadback(const AtlasLayout& layout,
                                          std::vector<EdgeScore>& scores) {
  const cv::Size size = layout.size();
  readback.resize(static_cast<size_t>(size.area()) * 2);
  gl.BindFramebuffer(GL_FRAMEBUFFER, atlas_u8.fbo.id());
  gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
  gl.PixelStorei(GL_PACK_ALIGNMENT, 1);
  gl.PixelStorei(GL_PACK_ROW_LENGTH, 0);
  gl.ReadPixels(0, 0, size.width, size.height, GL_RG, GL_UNSIGNED_BYTE, readback.data());
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);

  sum_m.assign(layout.count, 0);
  sum_n.assign(layout.count, 0);
  const int tw = layout.tile.width;
  for (int y = 0; y < size.height; ++y) {
    const int tile_row = y / layout.tile.height;
    const uint8_t* row = readback.data() + static_cast<size_t>(y) * size.width * 2;
    for (int c = 0; c < layout.columns; ++c) {
      const int t = tile_row * layout.columns + c;
      if (t >= layout.count) break;
      const uint8_t* p = row + static_cast<size_t>(c) * tw * 2;
      uint32_t m = 0, n = 0;
      for (int x = 0; x < tw; ++x) {
        m += p[2 * x];
        n += p[2 * x + 1];
      }
      sum_m[t] += m;
      sum_n[t] += n;
    }
  }
  for (int t = 0; t < layout.count; ++t)
    scores[drawn[layout.first + t]] = {sum_m[t] / 255.0f, sum_n[t] / 255.0f};
}

void GlLikelihood::Impl::reduceByCompute(const AtlasLayout& layout, const Target& atlas) {
  reduce.set("u_first", layout.first);
  reduce.set("u_columns", layout.columns);
  setInts(gl, reduce, "u_tile", layout.tile.width, layout.tile.height);
  reduce.use();
  bindTexture(gl, 0, atlas.texture.id());
  gl.BindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, score_buffer.id());
  gl.DispatchCompute(static_cast<GLuint>(layout.count), 1, 1);
  gl.UseProgram(0);
}

GlLikelihood::GlLikelihood(gl::Context& context, const Camera& camera,
                           const EdgeParams& camera_edges, const EdgeParams& model_edges,
                           const GlLikelihoodOptions& options)
    : context_(context) {
  std::optional<gl::ScopedCurrent> current;
  if (!context.isCurrent()) current.emplace(context);
  impl_ = std::make_unique<Impl>(context, camera, camera_edges, model_edges, options);
}

GlLikelihood::~GlLikelihood() {
  // GL names need their context current to be deleted (as in MeshRenderer's destructor).
  if (context_.isCurrent()) return;
  try {
    context_.makeCurrent();
    impl_.reset();
    context_.release();
  } catch (const std::exception&) {
    impl_.release();  // leak rather than call GL without a context
  }
}

int GlLikelihood::addObject(const gl::MeshRenderer& renderer) {
  Impl& d = *impl_;
  auto obj = std::make_unique<Object>();
  obj->renderer = &renderer;
  const Mesh& mesh = renderer.mesh();
  obj->centre = mesh.boundingCenter().cast<double>();
  obj->radius = mesh.boundingRadius();
  obj->vao = gl::VertexArray(d.gl);
  obj->vertices = gl::Buffer(d.gl);
  obj->face_flags = gl::Buffer(d.gl);

  const std::vector<Corner> corners = buildCorners(mesh);
  obj->corner_count = static_cast<GLsizei>(corners.size());
  d.gl.BindVertexArray(obj->vao.id());
  d.gl.BindBuffer(GL_ARRAY_BUFFER, obj->vertices.id());
  d.gl.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(corners.size() * sizeof(Corner)),
                  corners.data(), GL_STATIC_DRAW);
  const auto stride = static_cast<GLsizei>(sizeof(Corner));
  auto offset = [](size_t bytes) { return reinterpret_cast<const void*>(bytes); };
  d.gl.EnableVertexAttribArray(0);
  d.gl.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, offset(offsetof(Corner, position)));
  d.gl.EnableVertexAttribArray(1);
  d.gl.VertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, stride, offset(offsetof(Corner, uv)));
  d.gl.EnableVertexAttribArray(2);
  d.gl.VertexAttribIPointer(2, 1, GL_INT, stride, offset(offsetof(Corner, face)));
  d.gl.EnableVertexAttribArray(3);
  d.gl.VertexAttribPointer(3, 3, GL_FLOAT, GL_FALSE, stride, offset(offsetof(Corner, normal)));
  d.gl.BindVertexArray(0);
  d.gl.BindBuffer(GL_ARRAY_BUFFER, 0);

  obj->uploaded_flags.assign(faceSlots(mesh), 0);
  d.gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, obj->face_flags.id());
  d.gl.BufferData(GL_SHADER_STORAGE_BUFFER,
                  static_cast<GLsizeiptr>(obj->uploaded_flags.size() * sizeof(uint32_t)),
                  obj->uploaded_flags.data(), GL_DYNAMIC_DRAW);
  d.gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  d.syncTexture(*obj);
  checkGlError(d.gl, "GlLikelihood::addObject");
  d.objects.push_back(std::move(obj));
  return static_cast<int>(d.objects.size()) - 1;
}

void GlLikelihood::setFrame(const cv::Mat& grey, cv::Rect roi) {
  Impl& d = *impl_;
  if (grey.type() != CV_32F) throw Error("GlLikelihood::setFrame: expected CV_32F grey image");
  if (grey.cols != d.camera.width() || grey.rows != d.camera.height())
    throw Error("frame size does not match the camera");
  const cv::Rect image(0, 0, grey.cols, grey.rows);
  roi &= image;
  // The CPU chain yields no edges for ROIs under 3 pixels; an empty camera ROI does the same.
  d.camera_roi = roi.width >= 3 && roi.height >= 3 ? roi : cv::Rect();
  d.camera_dirty = true;
  if (d.camera_roi.area() == 0) return;

  const int border = chainBorder(d.camera_params);
  const cv::Rect padded =
      (roi + cv::Size(2 * border, 2 * border) - cv::Point(border, border)) & image;
  // The frame's one upload per frame: the padded ROI straight out of the caller's Mat.
  d.gl.BindTexture(GL_TEXTURE_2D, d.frame.id());
  d.gl.PixelStorei(GL_UNPACK_ALIGNMENT, 4);
  d.gl.PixelStorei(GL_UNPACK_ROW_LENGTH, static_cast<GLint>(grey.step1()));
  d.gl.TexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, padded.width, padded.height, GL_RED, GL_FLOAT,
                     grey.ptr<float>(padded.y) + padded.x);
  d.gl.PixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  d.gl.BindTexture(GL_TEXTURE_2D, 0);

  d.extractThinEdges(d.blur, d.frame.id(), padded.size(), roi.tl() - padded.tl(), roi.size(),
                     d.camera_kernel, d.camera_params.min_gradient);
  d.spreadCameraEdges();
  d.restoreState();
  checkGlError(d.gl, "GlLikelihood::setFrame");
}

void GlLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                     const gl::ShadingOptions& shading) {
  Impl& d = *impl_;
  Object& obj = d.object(object);
  if (!camera_T_object.matrix().allFinite())
    throw Error("GlLikelihood::setRepresentative: pose is not finite");
  obj.valid = false;
  d.syncTexture(obj);
  d.updateFaceFlags(obj, shading);
  const Mesh& mesh = obj.renderer->mesh();
  const cv::Rect full = gl::MeshRenderer::projectedBounds(mesh, d.camera, camera_T_object, 0);
  if (full.area() <= 0) return;
  obj.scale = d.chooseScale(full);
  obj.working = obj.scale == 1.0 ? d.camera : d.camera.scaled(obj.scale);
  // The same 4-pixel margin as the CPU backend, so silhouettes are surrounded by background.
  obj.roi = gl::MeshRenderer::projectedBounds(mesh, *obj.working, camera_T_object, 4);
  if (obj.roi.width < 4 || obj.roi.height < 4) return;

  d.renderView(obj, camera_T_object, shading);
  d.extractThinEdges(d.blur_bgr8, d.view_colour.texture.id(), obj.roi.size(), cv::Point(0, 0),
                     obj.roi.size(), d.model_kernel, d.model_params.min_gradient);
  obj.edges.ensure(d.gl, GL_RGBA32F, obj.roi.size(), false);
  setInts(d.gl, d.attach, "u_size", obj.roi.width, obj.roi.height);
  bindTexture(d.gl, 0, d.thin.texture.id());
  bindTexture(d.gl, 1, d.view_depth.id());
  d.runPass(d.attach, obj.edges, obj.roi.size());
  d.restoreState();
  checkGlError(d.gl, "GlLikelihood::setRepresentative");
  obj.representative = camera_T_object;
  obj.valid = true;
}

bool GlLikelihood::evaluateViewCorrected(int object, const std::vector<Isometry3d>& camera_T_object,
                                         std::vector<EdgeScore>& scores) {
  impl_->view_corrected = true;
  try {
    evaluate(object, camera_T_object, scores);
  } catch (...) {
    impl_->view_corrected = false;
    throw;
  }
  impl_->view_corrected = false;
  return true;
}

void GlLikelihood::evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                            std::vector<EdgeScore>& scores) {
  Impl& d = *impl_;
  const Object& obj = d.object(object);
  scores.assign(camera_T_object.size(), EdgeScore{});
  if (!obj.valid || camera_T_object.empty()) return;
  Eigen::Vector2f depth;
  const cv::Rect region = d.collectDrawn(obj, camera_T_object, depth);
  if (d.drawn.empty()) return;

  gl::uploadStorageBuffer(d.gl, d.pose_buffer, d.pose_capacity, d.pose_data.data(),
                          d.pose_data.size() * sizeof(float));
  const bool compute = d.reduction == AtlasReduction::Compute;
  if (compute)
    gl::ensureStorageBuffer(d.gl, d.score_buffer, d.score_capacity,
                            d.drawn.size() * 2 * sizeof(float));

  d.updateCameraStrength();
  d.planBatches(region.size());
  for (const AtlasLayout& layout : d.batches) {
    Target& atlas = compute ? d.atlas_f32 : d.atlas_u8;
    d.drawBatch(obj, layout, region, depth, atlas);
    if (compute)
      d.reduceByCompute(layout, atlas);
    else
      d.reduceByReadback(layout, scores);
  }
  if (compute) {
    d.score_data.resize(d.drawn.size() * 2);
    d.gl.MemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
    d.gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, d.score_buffer.id());
    d.gl.GetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0,
                          static_cast<GLsizeiptr>(d.score_data.size() * sizeof(float)),
                          d.score_data.data());
    d.gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    for (size_t k = 0; k < d.drawn.size(); ++k)
      scores[d.drawn[k]] = {d.score_data[2 * k], d.score_data[2 * k + 1]};
  }
  checkGlError(d.gl, "GlLikelihood::evaluate");
}

void GlLikelihood::setCoarseness(double coarseness) { impl_->setCoarseness(coarseness); }

AtlasReduction GlLikelihood::reduction() const { return impl_->reduction; }

void GlLikelihood::setReduction(AtlasReduction reduction) {
  if (reduction == AtlasReduction::Auto)
    reduction = impl_->software ? AtlasReduction::Readback : AtlasReduction::Compute;
  impl_->reduction = reduction;
}

double GlLikelihood::workingScale(int object) const { return impl_->object(object).scale; }

EdgeImage GlLikelihood::cameraEdges() const {
  const Impl& d = *impl_;
  EdgeImage out;
  out.roi = d.camera_roi;
  out.strength = cv::Mat::zeros(d.camera_roi.size(), CV_8U);
  out.orientation = cv::Mat::zeros(d.camera_roi.size(), CV_8U);
  out.distance = cv::Mat(d.camera_roi.size(), CV_8U, cv::Scalar(255));
  if (d.camera_roi.area() == 0) return out;
  const EdgeParams& p = d.camera_params;
  cv::Mat texels(d.camera_roi.size(), CV_32FC2);
  d.gl.BindFramebuffer(GL_FRAMEBUFFER, d.camera_distance.fbo.id());
  d.gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
  d.gl.PixelStorei(GL_PACK_ALIGNMENT, 4);
  d.gl.PixelStorei(GL_PACK_ROW_LENGTH, 0);
  d.gl.ReadPixels(0, 0, texels.cols, texels.rows, GL_RG, GL_FLOAT, texels.data);
  d.gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
  for (int y = 0; y < texels.rows; ++y)
    for (int x = 0; x < texels.cols; ++x) {
      const cv::Vec2f t = texels.at<cv::Vec2f>(y, x);
      if (t[0] < 0) continue;
      out.distance.at<uint8_t>(y, x) =
          static_cast<uint8_t>(std::lround(t[0] * kDistanceUnitsPerPixel));
      out.orientation.at<uint8_t>(y, x) =
          static_cast<uint8_t>(std::lround(t[1] / M_PI * 256.0) & 255);
      if (t[0] <= p.spread_levels + 0.5f)
        out.strength.at<uint8_t>(y, x) =
            static_cast<uint8_t>(std::lround(255.0f * std::pow(p.spread_decay, t[0])));
    }
  return out;
}

cv::Mat GlLikelihood::modelEdgeTexture(int object, cv::Rect* roi) const {
  const Impl& d = *impl_;
  const Object& obj = d.object(object);
  if (roi) *roi = obj.valid ? obj.roi : cv::Rect();
  if (!obj.valid) return cv::Mat();
  cv::Mat texels(obj.roi.size(), CV_32FC4);
  d.gl.BindFramebuffer(GL_FRAMEBUFFER, obj.edges.fbo.id());
  d.gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
  d.gl.PixelStorei(GL_PACK_ALIGNMENT, 4);
  d.gl.PixelStorei(GL_PACK_ROW_LENGTH, 0);
  d.gl.ReadPixels(0, 0, texels.cols, texels.rows, GL_RGBA, GL_FLOAT, texels.data);
  d.gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
  return texels;
}

}  // namespace blort
