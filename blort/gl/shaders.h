#pragma once
// Access to the GLSL sources embedded at build time (cmake/EmbedShaders.cmake).
#include <string_view>

namespace blort::gl {

/// Source text of shaders/<file_name> (e.g. "mesh.vert.glsl"); throws std::runtime_error when
/// no shader of that name was embedded. Defined in the generated embedded_shaders.cpp.
std::string_view embeddedShader(std::string_view file_name);

}  // namespace blort::gl
