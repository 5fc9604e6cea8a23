#include "blort/gl/program.h"

#include <algorithm>

#include "blort/core/error.h"
#include "blort/gl/shaders.h"

namespace blort::gl {
namespace {

void createNames(const Api& api, ObjectKind kind, GLuint* id) {
  switch (kind) {
    case ObjectKind::Buffer:
      api.GenBuffers(1, id);
      break;
    case ObjectKind::Texture:
      api.GenTextures(1, id);
      break;
    case ObjectKind::Framebuffer:
      api.GenFramebuffers(1, id);
      break;
    case ObjectKind::Renderbuffer:
      api.GenRenderbuffers(1, id);
      break;
    case ObjectKind::VertexArray:
      api.GenVertexArrays(1, id);
      break;
    case ObjectKind::Sampler:
      api.GenSamplers(1, id);
      break;
  }
}

void deleteNames(const Api& api, ObjectKind kind, const GLuint* id) {
  switch (kind) {
    case ObjectKind::Buffer:
      api.DeleteBuffers(1, id);
      break;
    case ObjectKind::Texture:
      api.DeleteTextures(1, id);
      break;
    case ObjectKind::Framebuffer:
      api.DeleteFramebuffers(1, id);
      break;
    case ObjectKind::Renderbuffer:
      api.DeleteRenderbuffers(1, id);
      break;
    case ObjectKind::VertexArray:
      api.DeleteVertexArrays(1, id);
      break;
    case ObjectKind::Sampler:
      api.DeleteSamplers(1, id);
      break;
  }
}

std::string shaderLog(const Api& api, GLuint shader) {
  GLint length = 0;
  api.GetShaderiv(shader, GL_INFO_LOG_LENGTH, &length);
  std::string log(static_cast<size_t>(std::max(length, 1)), '\0');
  api.GetShaderInfoLog(shader, length, nullptr, log.data());
  return log.c_str();
}

std::string programLog(const Api& api, GLuint program) {
  GLint length = 0;
  api.GetProgramiv(program, GL_INFO_LOG_LENGTH, &length);
  std::string log(static_cast<size_t>(std::max(length, 1)), '\0');
  api.GetProgramInfoLog(program, length, nullptr, log.data());
  return log.c_str();
}

/// Inserts defines after the first #version line (GLSL requires #version to come first).
std::string withDefines(const std::string& text, const std::string& defines) {
  if (defines.empty()) return text;
  const size_t version = text.find("#version");
  if (version == std::string::npos) return defines + "\n" + text;
  const size_t eol = text.find('\n', version);
  if (eol == std::string::npos) return text + "\n" + defines + "\n";
  return text.substr(0, eol + 1) + defines + "\n" + text.substr(eol + 1);
}

GLuint compile(const Api& api, const ShaderSource& source, const std::string& defines) {
  const GLuint shader = api.CreateShader(source.stage);
  if (!shader) throw Error("glCreateShader failed for " + source.name);
  const std::string text = withDefines(source.text, defines);
  const char* ptr = text.c_str();
  api.ShaderSource(shader, 1, &ptr, nullptr);
  api.CompileShader(shader);
  GLint ok = GL_FALSE;
  api.GetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    const std::string log = shaderLog(api, shader);
    api.DeleteShader(shader);
    throw Error("GLSL compile error in " + source.name + ": " + log);
  }
  return shader;
}

GLuint link(const Api& api, const std::vector<ShaderSource>& sources, const std::string& defines) {
  std::vector<GLuint> shaders;
  auto delete_shaders = [&] {
    for (GLuint s : shaders) api.DeleteShader(s);
  };
  std::string names;
  try {
    for (const ShaderSource& s : sources) {
      shaders.push_back(compile(api, s, defines));
      names += (names.empty() ? "" : "+") + s.name;
    }
  } catch (...) {
    delete_shaders();
    throw;
  }
  const GLuint program = api.CreateProgram();
  for (GLuint s : shaders) api.AttachShader(program, s);
  api.LinkProgram(program);
  for (GLuint s : shaders) api.DetachShader(program, s);
  delete_shaders();
  GLint ok = GL_FALSE;
  api.GetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    const std::string log = programLog(api, program);
    api.DeleteProgram(program);
    throw Error("GLSL link error in " + names + ": " + log);
  }
  return program;
}

std::string glErrorName(GLenum code) {
  switch (code) {
    case GL_INVALID_ENUM:
      return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE:
      return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION:
      return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION:
      return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY:
      return "GL_OUT_OF_MEMORY";
    default:
      return "GL error " + std::to_string(code);
  }
}

}  // namespace

template <ObjectKind K>
ObjectName<K>::ObjectName(const Api& api) : api_(&api) {
  createNames(api, K, &id_);
  if (!id_) throw Error("OpenGL could not create an object name");
}

template <ObjectKind K>
void ObjectName<K>::reset() {
  if (id_ && api_) deleteNames(*api_, K, &id_);
  id_ = 0;
}

template class ObjectName<ObjectKind::Buffer>;
template class ObjectName<ObjectKind::Texture>;
template class ObjectName<ObjectKind::Framebuffer>;
template class ObjectName<ObjectKind::Renderbuffer>;
template class ObjectName<ObjectKind::VertexArray>;
template class ObjectName<ObjectKind::Sampler>;

GLenum shaderStageFromName(std::string_view file_name) {
  auto ends_with = [&](std::string_view suffix) {
    return file_name.size() >= suffix.size() &&
           file_name.substr(file_name.size() - suffix.size()) == suffix;
  };
  if (ends_with(".vert.glsl")) return GL_VERTEX_SHADER;
  if (ends_with(".frag.glsl")) return GL_FRAGMENT_SHADER;
  if (ends_with(".geom.glsl")) return GL_GEOMETRY_SHADER;
  if (ends_with(".comp.glsl")) return GL_COMPUTE_SHADER;
  throw Error("cannot tell the shader stage of '" + std::string(file_name) +
              "' (expected .vert/.frag/.geom/.comp.glsl)");
}

void ensureStorageBuffer(const Api& api, Buffer& buffer, size_t& capacity, size_t bytes) {
  if (buffer && bytes <= capacity) return;
  capacity = std::max(bytes, 2 * capacity);
  buffer = Buffer(api);
  api.BindBuffer(GL_SHADER_STORAGE_BUFFER, buffer.id());
  api.BufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(capacity), nullptr,
                 GL_DYNAMIC_DRAW);
  api.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
}

void uploadStorageBuffer(const Api& api, Buffer& buffer, size_t& capacity, const void* data,
                         size_t bytes) {
  ensureStorageBuffer(api, buffer, capacity, bytes);
  if (bytes == 0) return;
  api.BindBuffer(GL_SHADER_STORAGE_BUFFER, buffer.id());
  api.BufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(bytes), data);
  api.BindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
}

void checkGlError(const Api& api, const char* what) {
  std::string errors;
  // Several flags may be set at once; glGetError returns and clears one per call.
  for (int i = 0; i < 8; ++i) {
    const GLenum code = api.GetError();
    if (code == GL_NO_ERROR) break;
    errors += (errors.empty() ? "" : ", ") + glErrorName(code);
  }
  if (!errors.empty()) throw Error(std::string("OpenGL error in ") + what + ": " + errors);
}

Program::Program(const Api& api, std::initializer_list<std::string_view> shader_files,
                 const std::string& defines) {
  std::vector<ShaderSource> sources;
  for (std::string_view file : shader_files) {
    std::string text;
    try {
      text = std::string(embeddedShader(file));
    } catch (const std::exception& e) {
      throw Error(e.what());
    }
    sources.push_back({shaderStageFromName(file), std::string(file), std::move(text)});
  }
  *this = fromSources(api, sources, defines);
}

Program Program::fromSources(const Api& api, const std::vector<ShaderSource>& sources,
                             const std::string& defines) {
  Program program;
  program.id_ = link(api, sources, defines);
  program.api_ = &api;
  return program;
}

Program::~Program() { reset(); }

Program::Program(Program&& other) noexcept
    : api_(other.api_), id_(other.id_), locations_(std::move(other.locations_)) {
  other.id_ = 0;
}

Program& Program::operator=(Program&& other) noexcept {
  if (this != &other) {
    reset();
    api_ = other.api_;
    id_ = other.id_;
    locations_ = std::move(other.locations_);
    other.id_ = 0;
  }
  return *this;
}

void Program::reset() {
  if (id_ && api_) api_->DeleteProgram(id_);
  id_ = 0;
  locations_.clear();
}

void Program::use() const { api_->UseProgram(id_); }

GLint Program::location(const std::string& name) const {
  auto it = locations_.find(name);
  if (it != locations_.end()) return it->second;
  const GLint loc = api_->GetUniformLocation(id_, name.c_str());
  locations_.emplace(name, loc);
  return loc;
}

void Program::set(const std::string& name, int value) const {
  api_->ProgramUniform1i(id_, location(name), value);
}
void Program::set(const std::string& name, unsigned value) const {
  api_->ProgramUniform1ui(id_, location(name), value);
}
void Program::set(const std::string& name, float value) const {
  api_->ProgramUniform1f(id_, location(name), value);
}
void Program::set(const std::string& name, const Eigen::Vector2f& v) const {
  api_->ProgramUniform2f(id_, location(name), v.x(), v.y());
}
void Program::set(const std::string& name, const Eigen::Vector3f& v) const {
  api_->ProgramUniform3f(id_, location(name), v.x(), v.y(), v.z());
}
void Program::set(const std::string& name, const Eigen::Vector4f& v) const {
  api_->ProgramUniform4f(id_, location(name), v.x(), v.y(), v.z(), v.w());
}
// Eigen matrices are column-major like GLSL's, so no transpose.
void Program::set(const std::string& name, const Eigen::Matrix3f& m) const {
  api_->ProgramUniformMatrix3fv(id_, location(name), 1, GL_FALSE, m.data());
}
void Program::set(const std::string& name, const Eigen::Matrix4f& m) const {
  api_->ProgramUniformMatrix4fv(id_, location(name), 1, GL_FALSE, m.data());
}

}  // namespace blort::gl
