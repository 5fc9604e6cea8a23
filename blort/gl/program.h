#pragma once
// Small RAII helpers over a context's Api: GL object names and linked shader programs.
#include <Eigen/Core>
#include <initializer_list>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "blort/gl/gl_api.h"

namespace blort::gl {

/// Kinds of GL object names ObjectName can own.
enum class ObjectKind { Buffer, Texture, Framebuffer, Renderbuffer, VertexArray, Sampler };

/// Owns one GL object name of kind K; deletes it (through the Api it was made with) on
/// destruction, so the owning context must be current then. Move-only.
template <ObjectKind K>
class ObjectName {
 public:
  ObjectName() = default;
  explicit ObjectName(const Api& api);
  ~ObjectName() { reset(); }
  ObjectName(ObjectName&& other) noexcept : api_(other.api_), id_(other.id_) { other.id_ = 0; }
  ObjectName& operator=(ObjectName&& other) noexcept {
    if (this != &other) {
      reset();
      api_ = other.api_;
      id_ = other.id_;
      other.id_ = 0;
    }
    return *this;
  }
  ObjectName(const ObjectName&) = delete;
  ObjectName& operator=(const ObjectName&) = delete;

  GLuint id() const { return id_; }
  explicit operator bool() const { return id_ != 0; }
  /// Deletes the object now (no-op when empty).
  void reset();

 private:
  const Api* api_ = nullptr;
  GLuint id_ = 0;
};

using Buffer = ObjectName<ObjectKind::Buffer>;
using Texture = ObjectName<ObjectKind::Texture>;
using Framebuffer = ObjectName<ObjectKind::Framebuffer>;
using Renderbuffer = ObjectName<ObjectKind::Renderbuffer>;
using VertexArray = ObjectName<ObjectKind::VertexArray>;
using Sampler = ObjectName<ObjectKind::Sampler>;

extern template class ObjectName<ObjectKind::Buffer>;
extern template class ObjectName<ObjectKind::Texture>;
extern template class ObjectName<ObjectKind::Framebuffer>;
extern template class ObjectName<ObjectKind::Renderbuffer>;
extern template class ObjectName<ObjectKind::VertexArray>;
extern template class ObjectName<ObjectKind::Sampler>;

/// One shader stage's source for Program::fromSources.
struct ShaderSource {
  GLenum stage;      ///< GL_VERTEX_SHADER, GL_FRAGMENT_SHADER, GL_COMPUTE_SHADER, ...
  std::string name;  ///< for error messages
  std::string text;
};

/// A linked GLSL program. Uniform setters use glProgramUniform*, so the program need not be
/// in use; unknown uniform names are ignored (GL semantics for location -1). Move-only.
class Program {
 public:
  Program() = default;
  /// Compiles and links embedded shaders by file name; the stage follows from the suffix
  /// (.vert.glsl, .frag.glsl, .geom.glsl, .comp.glsl). `defines` (e.g. "#define N 4\n") is
  /// inserted after each #version line. Throws blort::Error with the shader name and info log.
  Program(const Api& api, std::initializer_list<std::string_view> shader_files,
          const std::string& defines = "");
  /// Compiles and links the given sources (same error behaviour).
  static Program fromSources(const Api& api, const std::vector<ShaderSource>& sources,
                             const std::string& defines = "");
  ~Program();
  Program(Program&& other) noexcept;
  Program& operator=(Program&& other) noexcept;
  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;

  GLuint id() const { return id_; }
  void use() const;
  /// Uniform location (cached), -1 when the program has no such active uniform.
  GLint location(const std::string& name) const;

  void set(const std::string& name, int value) const;
  void set(const std::string& name, unsigned value) const;
  void set(const std::string& name, bool value) const { set(name, value ? 1 : 0); }
  void set(const std::string& name, float value) const;
  void set(const std::string& name, const Eigen::Vector2f& value) const;
  void set(const std::string& name, const Eigen::Vector3f& value) const;
  void set(const std::string& name, const Eigen::Vector4f& value) const;
  void set(const std::string& name, const Eigen::Matrix3f& value) const;
  void set(const std::string& name, const Eigen::Matrix4f& value) const;

 private:
  void reset();
  const Api* api_ = nullptr;
  GLuint id_ = 0;
  mutable std::unordered_map<std::string, GLint> locations_;
};

/// Shader stage for an embedded shader file name from its suffix; throws blort::Error.
GLenum shaderStageFromName(std::string_view file_name);

/// Grows a shader storage buffer to at least `bytes` (never shrinks; doubles, so repeated growth
/// costs amortised O(1)). The contents are undefined after a growth: every user rewrites them.
void ensureStorageBuffer(const Api& api, Buffer& buffer, size_t& capacity, size_t bytes);
/// ensureStorageBuffer, then `bytes` of `data` written at offset 0.
void uploadStorageBuffer(const Api& api, Buffer& buffer, size_t& capacity, const void* data,
                         size_t bytes);

/// Throws blort::Error naming `what` and the GL error code(s) when glGetError reports any.
void checkGlError(const Api& api, const char* what);

}  // namespace blort::gl
