#include "blort/gl/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/gl/mesh_corners.h"
#include "blort/gl/program.h"

namespace blort::gl {
namespace {

/// GL_CCW or GL_CW: the window-space winding of a camera-facing triangle under `projection`.
/// Camera::glProjection flips y so that framebuffer row 0 is image row 0, which mirrors the
/// winding; asking the matrix keeps culling right whatever convention it uses.
GLenum frontFaceWinding(const Eigen::Matrix4f& projection, float z) {
  // Triangle in the camera frame (OpenCV axes) whose normal (b-a)x(c-a) points at the camera.
  const Eigen::Vector4f a(0, 0, z, 1), b(0, 0.1f * z, z, 1), c(0.1f * z, 0, z, 1);
  auto ndc = [&](const Eigen::Vector4f& p) {
    const Eigen::Vector4f q = projection * p;
    return Eigen::Vector2f(q.x() / q.w(), q.y() / q.w());
  };
  const Eigen::Vector2f ab = ndc(b) - ndc(a), ac = ndc(c) - ndc(a);
  return ab.x() * ac.y() - ab.y() * ac.x() > 0 ? GL_CCW : GL_CW;
}

/// Converts any 8-bit 1/3/4-channel image to continuous BGR.
cv::Mat continuousBgr(const cv::Mat& image) {
  if (image.depth() != CV_8U) throw Error("MeshRenderer::setTexture: texture must be 8-bit");
  cv::Mat bgr;
  if (image.channels() == 3) {
    bgr = image.isContinuous() ? image : image.clone();
  } else if (image.channels() == 1) {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  } else {
    throw Error("MeshRenderer::setTexture: texture must have 1, 3 or 4 channels");
  }
  return bgr;
}

}  // namespace

/// GPU objects of one MeshRenderer: vertex data, texture, per-face flags and the render target.
struct MeshRenderer::Impl {
  explicit Impl(const Api& api)
      : gl(api),
        program(api, {"mesh.vert.glsl", "mesh.frag.glsl"}),
        vao(api),
        vertices(api),
        face_flags(api) {}

  const Api& gl;
  Program program;
  VertexArray vao;
  Buffer vertices;
  GLsizei corner_count = 0;
  Buffer face_flags;                     // SSBO, one uint per face slot
  std::vector<uint32_t> uploaded_flags;  // what face_flags holds, to skip redundant uploads
  Texture texture;
  bool has_texture = false;

  // Render target, grown on demand and reused between renders.
  Framebuffer fbo;
  Texture colour_target, face_target, depth_target;
  Renderbuffer depth_buffer;
  cv::Size capacity{0, 0};

  void uploadVertices(const Mesh& mesh);
  void uploadTexture(const cv::Mat& texture_bgr);
  void updateFaceFlags(const Mesh& mesh, const ShadingOptions& shading);
  void ensureTarget(cv::Size size);
  void draw(bool visible, const Eigen::Matrix4f& projection, const Eigen::Matrix4f& camera_T_object,
            GLenum front_face, const ShadingOptions& shading, cv::Size size);
  RenderedView readBack(cv::Rect roi) const;
};

void MeshRenderer::Impl::uploadVertices(const Mesh& mesh) {
  const std::vector<Corner> corners = buildCorners(mesh);
  corner_count = static_cast<GLsizei>(corners.size());
  gl.BindVertexArray(vao.id());
  gl.BindBuffer(GL_ARRAY_BUFFER, vertices.id());
  gl.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(corners.size() * sizeof(Corner)),
                corners.data(), GL_STATIC_DRAW);
  const auto stride = static_cast<GLsizei>(sizeof(Corner));
  auto offset = [](size_t bytes) { return reinterpret_cast<const void*>(bytes); };
  gl.EnableVertexAttribArray(0);
  gl.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, offset(offsetof(Corner, position)));
  gl.EnableVertexAttribArray(1);
  gl.VertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, stride, offset(offsetof(Corner, uv)));
  gl.EnableVertexAttribArray(2);
  gl.VertexAttribIPointer(2, 1, GL_INT, stride, offset(offsetof(Corner, face)));
  gl.EnableVertexAttribArray(3);
  gl.VertexAttribPointer(3, 3, GL_FLOAT, GL_FALSE, stride, offset(offsetof(Corner, normal)));
  gl.BindVertexArray(0);
  gl.BindBuffer(GL_ARRAY_BUFFER, 0);

  uploaded_flags.assign(faceSlots(mesh), 0);
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, face_flags.id());
  gl.BufferData(GL_SHADER_STORAGE_BUFFER,
                static_cast<GLsizeiptr>(uploaded_flags.size() * sizeof(uint32_t)),
                uploaded_flags.data(), GL_DYNAMIC_DRAW);
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
}

void MeshRenderer::Impl::uploadTexture(const cv::Mat& texture_bgr) {
  const cv::Mat bgr = continuousBgr(texture_bgr);
  // Immutable storage, so a new texture object per upload (texture changes are rare).
  texture = uploadMeshTexture(gl, bgr);
}

void MeshRenderer::Impl::updateFaceFlags(const Mesh& mesh, const ShadingOptions& shading) {
  if (!shading.use_texture.empty() && shading.use_texture.size() != mesh.faceCount())
    throw Error("ShadingOptions::use_texture has " + std::to_string(shading.use_texture.size()) +
                " entries, mesh '" + mesh.name + "' has " + std::to_string(mesh.faceCount()) +
                " faces");
  std::vector<uint32_t> flags(uploaded_flags.size(), 0);
  if (has_texture) {
    const std::vector<bool>& source =
        shading.use_texture.empty() ? mesh.face_textured : shading.use_texture;
    for (size_t f = 0; f < source.size() && f < flags.size(); ++f) flags[f] = source[f] ? 1 : 0;
  }
  if (flags == uploaded_flags) return;
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, face_flags.id());
  gl.BufferSubData(GL_SHADER_STORAGE_BUFFER, 0,
                   static_cast<GLsizeiptr>(flags.size() * sizeof(uint32_t)), flags.data());
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  uploaded_flags = std::move(flags);
}

void MeshRenderer::Impl::ensureTarget(cv::Size size) {
  if (size.width <= capacity.width && size.height <= capacity.height) return;
  // Grow to the larger of old and new in each dimension, so alternating ROI shapes settle.
  capacity = cv::Size(std::max(size.width, capacity.width), std::max(size.height, capacity.height));
  auto make_texture = [&](GLenum format) {
    Texture t(gl);
    gl.BindTexture(GL_TEXTURE_2D, t.id());
    gl.TexStorage2D(GL_TEXTURE_2D, 1, format, capacity.width, capacity.height);
    gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    return t;
  };
  colour_target = make_texture(GL_RGBA8);
  face_target = make_texture(GL_R32I);
  depth_target = make_texture(GL_R32F);
  gl.BindTexture(GL_TEXTURE_2D, 0);
  depth_buffer = Renderbuffer(gl);
  gl.BindRenderbuffer(GL_RENDERBUFFER, depth_buffer.id());
  gl.RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, capacity.width, capacity.height);
  gl.BindRenderbuffer(GL_RENDERBUFFER, 0);

  fbo = Framebuffer(gl);
  gl.BindFramebuffer(GL_FRAMEBUFFER, fbo.id());
  gl.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colour_target.id(),
                          0);
  gl.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, face_target.id(), 0);
  gl.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT2, GL_TEXTURE_2D, depth_target.id(),
                          0);
  gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER,
                             depth_buffer.id());
  const GLenum status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw Error("MeshRenderer: framebuffer incomplete (status 0x" + cv::format("%x", status) +
                ") at " + std::to_string(capacity.width) + "x" + std::to_string(capacity.height));
}

void MeshRenderer::Impl::draw(bool visible, const Eigen::Matrix4f& projection,
                              const Eigen::Matrix4f& camera_T_object, GLenum front_face,
                              const ShadingOptions& shading, cv::Size size) {
  gl.BindFramebuffer(GL_FRAMEBUFFER, fbo.id());
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
  gl.DrawBuffers(3, buffers);
  gl.Viewport(0, 0, size.width, size.height);
  gl.Disable(GL_SCISSOR_TEST);
  gl.Disable(GL_BLEND);
  gl.ColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  gl.DepthMask(GL_TRUE);
  const GLfloat black[] = {0, 0, 0, 0}, zero[] = {0, 0, 0, 0}, far_depth = 1.0f;
  const GLint no_face[] = {-1, 0, 0, 0};
  gl.ClearBufferfv(GL_COLOR, 0, black);
  gl.ClearBufferiv(GL_COLOR, 1, no_face);
  gl.ClearBufferfv(GL_COLOR, 2, zero);
  gl.ClearBufferfv(GL_DEPTH, 0, &far_depth);
  if (!visible || corner_count == 0) return;

  gl.Enable(GL_DEPTH_TEST);
  gl.DepthFunc(GL_LESS);
  gl.Enable(GL_CULL_FACE);
  gl.CullFace(GL_BACK);
  gl.FrontFace(front_face);

  const Eigen::Vector3f light = shading.light_direction.norm() > 0
                                    ? Eigen::Vector3f(shading.light_direction.normalized())
                                    : Eigen::Vector3f(0, 0, -1);
  program.set("u_camera_T_object", camera_T_object);
  program.set("u_projection", projection);
  program.set("u_light", light);
  program.set("u_ambient", shading.ambient);
  program.set("u_light_textured", shading.light_textured);
  program.set("u_texture", 0);
  program.use();
  gl.ActiveTexture(GL_TEXTURE0);
  gl.BindTexture(GL_TEXTURE_2D, texture.id());
  gl.BindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, face_flags.id());
  gl.BindVertexArray(vao.id());
  gl.DrawArrays(GL_TRIANGLES, 0, corner_count);
  gl.BindVertexArray(0);
  gl.UseProgram(0);
  gl.Disable(GL_CULL_FACE);
  gl.Disable(GL_DEPTH_TEST);
}

RenderedView MeshRenderer::Impl::readBack(cv::Rect roi) const {
  RenderedView view;
  view.roi = roi;
  view.colour.create(roi.size(), CV_8UC3);
  view.face_id.create(roi.size(), CV_32S);
  view.depth.create(roi.size(), CV_32F);
  // The projection puts image row 0 at framebuffer row 0, and glReadPixels writes framebuffer
  // row 0 first, so rows come back in image order.
  gl.PixelStorei(GL_PACK_ALIGNMENT, 1);
  gl.PixelStorei(GL_PACK_ROW_LENGTH, 0);
  gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
  gl.ReadPixels(0, 0, roi.width, roi.height, GL_BGR, GL_UNSIGNED_BYTE, view.colour.data);
  gl.ReadBuffer(GL_COLOR_ATTACHMENT1);
  gl.ReadPixels(0, 0, roi.width, roi.height, GL_RED_INTEGER, GL_INT, view.face_id.data);
  gl.ReadBuffer(GL_COLOR_ATTACHMENT2);
  gl.ReadPixels(0, 0, roi.width, roi.height, GL_RED, GL_FLOAT, view.depth.data);
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
  return view;
}

MeshRenderer::MeshRenderer(Context& context, const Mesh& mesh) : context_(context), mesh_(mesh) {
  if (!context.isCurrent())
    throw Error("MeshRenderer: the GL context must be current on the calling thread");
  mesh_.validate();
  impl_ = std::make_unique<Impl>(context.api());
  impl_->uploadVertices(mesh_);
  impl_->uploadTexture(mesh_.texture.empty() ? cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(255))
                                             : mesh_.texture);
  impl_->has_texture = !mesh_.texture.empty();
  checkGlError(context.api(), "MeshRenderer upload");
}

MeshRenderer::~MeshRenderer() {
  // GL names belong to the context; deleting them needs it current. If it is current on
  // another thread we cannot bind it here and leave the names to the context's destruction.
  if (context_.isCurrent()) return;  // impl_ is destroyed with the context current
  try {
    context_.makeCurrent();
    impl_.reset();
    context_.release();
  } catch (const std::exception&) {
    impl_.release();  // leak the (small) Impl rather than call GL without a context
  }
}

void MeshRenderer::setTexture(const cv::Mat& texture_bgr) {
  if (texture_bgr.empty()) throw Error("MeshRenderer::setTexture: empty texture");
  impl_->uploadTexture(texture_bgr);
  impl_->has_texture = true;
  mesh_.texture = texture_bgr.clone();
  checkGlError(impl_->gl, "MeshRenderer::setTexture");
}

RenderedView MeshRenderer::render(const Camera& camera, const Isometry3d& camera_T_object,
                                  const ShadingOptions& shading, cv::Rect roi) const {
  if (!camera_T_object.matrix().allFinite())
    throw Error("MeshRenderer::render: pose is not finite");
  const cv::Rect image(0, 0, camera.width(), camera.height());
  if (roi.area() <= 0) roi = image;
  if ((roi & image) != roi)
    throw Error("MeshRenderer::render: roi " +
                cv::format("[%d,%d %dx%d]", roi.x, roi.y, roi.width, roi.height) + " outside the " +
                std::to_string(image.width) + "x" + std::to_string(image.height) + " image");
  if (!context_.isCurrent())
    throw Error("MeshRenderer::render: the GL context must be current on the calling thread");

  // Near/far planes enclose the bounding sphere (with slack); nothing to draw when it lies
  // entirely behind the camera.
  const Eigen::Vector3d centre = camera_T_object * mesh_.boundingCenter().cast<double>();
  const double radius = 1.01 * mesh_.boundingRadius() + 1e-6;
  const double far_m = centre.z() + radius;
  const bool visible = far_m > 1e-6;
  const double near_m = std::max(centre.z() - radius, far_m * 1e-4);

  // An ROI is the same pinhole camera with the principal point moved by -roi.tl().
  Eigen::Matrix3d K = camera.K();
  K(0, 2) -= roi.x;
  K(1, 2) -= roi.y;
  const Camera roi_camera(roi.width, roi.height, K);
  const Eigen::Matrix4f projection =
      visible ? roi_camera.glProjection(near_m, far_m) : Eigen::Matrix4f::Identity();
  const GLenum front = frontFaceWinding(projection, static_cast<float>((near_m + far_m) / 2));

  impl_->ensureTarget(roi.size());
  impl_->updateFaceFlags(mesh_, shading);
  impl_->draw(visible, projection, camera_T_object.matrix().cast<float>(), front, shading,
              roi.size());
  RenderedView view = impl_->readBack(roi);
  checkGlError(impl_->gl, "MeshRenderer::render");
  return view;
}

cv::Rect MeshRenderer::projectedBounds(const Mesh& mesh, const Camera& camera,
                                       const Isometry3d& camera_T_object, int margin_px) {
  const cv::Rect image(0, 0, camera.width(), camera.height());
  if (mesh.vertices.empty() || !camera_T_object.matrix().allFinite()) return {};
  Eigen::Vector3f lo = mesh.vertices.front(), hi = lo;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  constexpr double kMinZ = 1e-6;
  double u0 = INFINITY, v0 = INFINITY, u1 = -INFINITY, v1 = -INFINITY;
  int in_front = 0;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d p(corner & 1 ? hi.x() : lo.x(), corner & 2 ? hi.y() : lo.y(),
                            corner & 4 ? hi.z() : lo.z());
    const Eigen::Vector3d q = camera_T_object * p;
    if (q.z() <= kMinZ) continue;
    ++in_front;
    const Eigen::Vector2d uv = camera.project(q);
    u0 = std::min(u0, uv.x());
    v0 = std::min(v0, uv.y());
    u1 = std::max(u1, uv.x());
    v1 = std::max(v1, uv.y());
  }
  if (in_front == 0) return {};
  // A box straddling the camera plane projects unboundedly: be conservative.
  if (in_front < 8) return image;
  const double lim = 1e7;  // keeps the int conversion defined for near-degenerate poses
  auto clampd = [&](double x) { return std::min(std::max(x, -lim), lim); };
  // Pixel (x, y) covers [x-0.5, x+0.5]: keep every pixel the projected box touches.
  const int x0 = static_cast<int>(std::floor(clampd(u0 - 0.5))) - margin_px;
  const int y0 = static_cast<int>(std::floor(clampd(v0 - 0.5))) - margin_px;
  const int x1 = static_cast<int>(std::ceil(clampd(u1 + 0.5))) + margin_px;
  const int y1 = static_cast<int>(std::ceil(clampd(v1 + 0.5))) + margin_px;
  return cv::Rect(cv::Point(x0, y0), cv::Point(x1, y1)) & image;
}

}  // namespace blort::gl
