#include "blort/gl/gl_api.h"

#include <cstdio>
#include <vector>

#include "blort/core/error.h"

namespace blort::gl {
namespace {

/// Resolves "gl" + name into member; records the name when the loader does not know it.
template <typename Fn>
void resolve(Api::Loader loader, const char* name, Fn& member, std::vector<std::string>& missing) {
  const std::string full = std::string("gl") + name;
  member = reinterpret_cast<Fn>(loader(full.c_str()));
  if (!member) missing.push_back(full);
}

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

Api Api::load(Loader loader) {
  Api api;
  std::vector<std::string> missing, missing_45;
#define BLORT_GL_RESOLVE(type, name) resolve(loader, #name, api.name, missing);
  BLORT_GL_FUNCTIONS(BLORT_GL_RESOLVE)
#undef BLORT_GL_RESOLVE
#define BLORT_GL_RESOLVE_45(type, name) resolve(loader, #name, api.name, missing_45);
  BLORT_GL_FUNCTIONS_45(BLORT_GL_RESOLVE_45)
#undef BLORT_GL_RESOLVE_45
  if (!missing.empty()) throw Error("OpenGL functions not available: " + joined(missing));

  // glGetString(GL_VERSION) reads "4.5 (Core Profile) Mesa ..." or "4.6.0 NVIDIA ...".
  const auto* version = reinterpret_cast<const char*>(api.GetString(GL_VERSION));
  if (!version || std::sscanf(version, "%d.%d", &api.major_version, &api.minor_version) != 2)
    throw Error("OpenGL context reports no GL_VERSION (is it current?)");
  if (api.hasDirectStateAccess() && !missing_45.empty())
    throw Error("OpenGL " + std::string(version) + " lacks functions: " + joined(missing_45));
  return api;
}

}  // namespace blort::gl
