#pragma once
// Off-screen OpenGL 4.x core contexts without any display: EGL device (NVIDIA), EGL surfaceless
// (Mesa llvmpipe / GPU drivers), or OSMesa as fallback, chosen at run time.
#include <memory>
#include <string>

#include "blort/gl/gl_api.h"

namespace blort::gl {

/// Which windowing-system-free path created the context.
enum class Backend { Auto, EglDevice, EglSurfaceless, OSMesa };

/// "auto", "egl-device", "egl-surfaceless", "osmesa" -> Backend; throws blort::Error otherwise.
Backend parseBackend(const std::string& name);
std::string backendName(Backend backend);

/// An owned off-screen GL context (>= 4.3 core) with its own function table. Contexts are
/// independent: several may live in one process, each used by one thread at a time.
class Context {
 public:
  /// Creates a context. Backend::Auto honours the BLORT_GL environment variable
  /// (same names as parseBackend) and otherwise tries EGL device, EGL surfaceless, OSMesa in
  /// that order. Throws blort::Error listing what each attempt reported if none works.
  /// The new context is not current on any thread (call makeCurrent / ScopedCurrent).
  static std::unique_ptr<Context> create(Backend preferred = Backend::Auto);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  /// Binds the context to the calling thread (required before using api()).
  void makeCurrent();
  /// Unbinds it from the calling thread, so another thread may bind it.
  void release();
  /// True when this context is current on the calling thread.
  bool isCurrent() const;

  const Api& api() const { return api_; }
  Backend backend() const { return backend_; }
  /// GL_RENDERER string, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
  const std::string& renderer() const { return renderer_; }
  /// GL_VERSION string.
  const std::string& version() const { return version_; }
  /// True for CPU rasterisers (llvmpipe, softpipe, swrast): callers pick CPU-friendly paths.
  bool isSoftware() const;

 private:
  struct Impl;
  Context(std::unique_ptr<Impl> impl, Backend backend);
  /// Loads api_ and the renderer/version strings (binds the context briefly).
  void load();
  std::unique_ptr<Impl> impl_;
  Backend backend_;
  Api api_;
  std::string renderer_, version_;
};

/// RAII: makes a context current for a scope and releases it at the end.
class ScopedCurrent {
 public:
  explicit ScopedCurrent(Context& context) : context_(context) { context_.makeCurrent(); }
  ~ScopedCurrent() { context_.release(); }
  ScopedCurrent(const ScopedCurrent&) = delete;
  ScopedCurrent& operator=(const ScopedCurrent&) = delete;

 private:
  Context& context_;
};

}  // namespace blort::gl
