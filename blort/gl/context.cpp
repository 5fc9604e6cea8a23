#include "blort/gl/context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>

#include <cstdlib>
#include <map>
#include <mutex>
#include <vector>

#include "blort/core/error.h"

namespace blort::gl {

namespace {

/// One way of owning a GL context and binding it to threads (EGL or OSMesa).
struct Binding {
  virtual ~Binding() = default;
  /// Throws blort::Error when the context cannot be bound (e.g. current on another thread).
  virtual void makeCurrent() = 0;
  virtual void release() = 0;
  virtual bool isCurrent() const = 0;
  virtual Api::Loader loader() const = 0;
};

// GL version requested from every backend, best first; blort needs compute shaders and SSBOs.
constexpr int kVersions[][2] = {{4, 5}, {4, 3}};

// ---------------------------------------------------------------------------------------------
// EGL

std::string eglErrorName(EGLint code) {
  switch (code) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_CURRENT_SURFACE:
      return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_NATIVE_PIXMAP:
      return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW:
      return "EGL_BAD_NATIVE_WINDOW";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE:
      return "EGL_BAD_SURFACE";
    case EGL_CONTEXT_LOST:
      return "EGL_CONTEXT_LOST";
    default:
      return "EGL error " + std::to_string(code);
  }
}

std::string eglFailure(const char* what) {
  return std::string(what) + " failed (" + eglErrorName(eglGetError()) + ")";
}

bool hasExtension(const char* list, const char* name) {
  if (!list) return false;
  const std::string all = std::string(" ") + list + " ";
  return all.find(std::string(" ") + name + " ") != std::string::npos;
}

/// Counts eglInitialize calls per display. eglGetPlatformDisplay hands every caller the same
/// EGLDisplay and eglTerminate is not reference counted, so one Context terminating the display
/// would invalidate all the others: only the last user terminates it.
class DisplayRegistry {
 public:
  static DisplayRegistry& instance() {
    static DisplayRegistry registry;
    return registry;
  }
  /// Initialises display (if first user); throws std::string with the reason on failure.
  void acquire(EGLDisplay display) {
    std::lock_guard<std::mutex> lock(mutex_);
    int& users = users_[display];
    if (users == 0) {
      EGLint major = 0, minor = 0;
      if (!eglInitialize(display, &major, &minor)) {
        users_.erase(display);
        throw eglFailure("eglInitialize");
      }
    }
    ++users;
  }
  void releaseDisplay(EGLDisplay display) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = users_.find(display);
    if (it == users_.end()) return;
    if (--it->second == 0) {
      eglTerminate(display);
      users_.erase(it);
    }
  }

 private:
  std::mutex mutex_;
  std::map<EGLDisplay, int> users_;
};

/// A surfaceless EGL context on an initialised display (device or Mesa surfaceless platform).
class EglImpl final : public Binding {
 public:
  /// Takes over one reference on display (acquired by the caller); throws std::string.
  explicit EglImpl(EGLDisplay display) : display_(display) {
    try {
      createContext();
    } catch (...) {
      DisplayRegistry::instance().releaseDisplay(display_);
      throw;
    }
  }
  ~EglImpl() override {
    if (isCurrent()) release();
    eglDestroyContext(display_, context_);
    DisplayRegistry::instance().releaseDisplay(display_);
  }
  void makeCurrent() override {
    eglBindAPI(EGL_OPENGL_API);  // the bound API is per-thread state
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_))
      throw Error(eglFailure("eglMakeCurrent") + " (context current on another thread?)");
  }
  void release() override {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  }
  bool isCurrent() const override { return eglGetCurrentContext() == context_; }
  Api::Loader loader() const override { return &eglGetProcAddress; }

 private:
  void createContext() {
    const char* extensions = eglQueryString(display_, EGL_EXTENSIONS);
    // Rendering only into framebuffer objects needs no default framebuffer at all.
    if (!hasExtension(extensions, "EGL_KHR_surfaceless_context"))
      throw std::string("display lacks EGL_KHR_surfaceless_context");
    if (!eglBindAPI(EGL_OPENGL_API)) throw eglFailure("eglBindAPI(EGL_OPENGL_API)");
    EGLConfig config = EGL_NO_CONFIG_KHR;
    if (!hasExtension(extensions, "EGL_KHR_no_config_context")) config = chooseConfig();
    std::string reason;
    for (const auto& v : kVersions) {
      const EGLint attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                v[0],
                                EGL_CONTEXT_MINOR_VERSION,
                                v[1],
                                EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                EGL_NONE};
      context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, attribs);
      if (context_ != EGL_NO_CONTEXT) return;
      if (reason.empty()) reason = eglFailure("eglCreateContext(GL 4.5 core)");
    }
    throw reason;
  }
  EGLConfig chooseConfig() const {
    const EGLint attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                              EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (!eglChooseConfig(display_, attribs, &config, 1, &count) || count < 1)
      throw std::string("no EGL config with EGL_OPENGL_BIT");
    return config;
  }

  EGLDisplay display_;
  EGLContext context_ = EGL_NO_CONTEXT;
};

/// Client extensions (EGL_EXT_platform_*), queried without a display.
const char* eglClientExtensions() {
  const char* ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!ext) throw std::string("EGL has no client extensions (EGL_EXT_client_extensions)");
  return ext;
}

PFNEGLGETPLATFORMDISPLAYEXTPROC getPlatformDisplayFn() {
  auto fn = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (!fn) throw std::string("eglGetPlatformDisplayEXT unavailable");
  return fn;
}

std::unique_ptr<Binding> openEglDisplay(EGLenum platform, void* native) {
  EGLDisplay display = getPlatformDisplayFn()(platform, native, nullptr);
  if (display == EGL_NO_DISPLAY) throw eglFailure("eglGetPlatformDisplayEXT");
  DisplayRegistry::instance().acquire(display);
  return std::make_unique<EglImpl>(display);
}

std::unique_ptr<Binding> createEglSurfaceless() {
  if (!hasExtension(eglClientExtensions(), "EGL_MESA_platform_surfaceless"))
    throw std::string("EGL_MESA_platform_surfaceless not supported");
  return openEglDisplay(EGL_PLATFORM_SURFACELESS_MESA, nullptr);
}

std::unique_ptr<Binding> createEglDevice() {
  const char* client = eglClientExtensions();
  if (!hasExtension(client, "EGL_EXT_platform_device"))
    throw std::string("EGL_EXT_platform_device not supported");
  auto query_devices =
      reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  auto query_string = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(
      eglGetProcAddress("eglQueryDeviceStringEXT"));
  if (!query_devices || !query_string) throw std::string("eglQueryDevicesEXT unavailable");
  EGLint count = 0;
  if (!query_devices(0, nullptr, &count) || count < 1) throw std::string("no EGL devices");
  std::vector<EGLDeviceEXT> devices(static_cast<size_t>(count));
  query_devices(count, devices.data(), &count);
  devices.resize(static_cast<size_t>(count));
  // Hardware devices first: Mesa also lists a software (llvmpipe) device.
  std::vector<EGLDeviceEXT> ordered;
  for (int pass = 0; pass < 2; ++pass)
    for (EGLDeviceEXT d : devices)
      if (hasExtension(query_string(d, EGL_EXTENSIONS), "EGL_MESA_device_software") == (pass == 1))
        ordered.push_back(d);
  std::string reasons;
  for (size_t i = 0; i < ordered.size(); ++i) {
    try {
      return openEglDisplay(EGL_PLATFORM_DEVICE_EXT, ordered[i]);
    } catch (const std::string& reason) {
      reasons += (reasons.empty() ? "" : ", ") + ("device " + std::to_string(i) + ": " + reason);
    }
  }
  throw reasons;
}

// ---------------------------------------------------------------------------------------------
// OSMesa

/// An OSMesa core-profile context bound to a tiny owned colour buffer (OSMesa requires one);
/// all rendering goes to framebuffer objects.
class OSMesaImpl final : public Binding {
 public:
  OSMesaImpl() {
    std::string reason = "OSMesaCreateContextAttribs(core profile 4.5 / 4.3) returned null";
    for (const auto& v : kVersions) {
      const int attribs[] = {OSMESA_FORMAT,
                             OSMESA_RGBA,
                             OSMESA_DEPTH_BITS,
                             0,
                             OSMESA_PROFILE,
                             OSMESA_CORE_PROFILE,
                             OSMESA_CONTEXT_MAJOR_VERSION,
                             v[0],
                             OSMESA_CONTEXT_MINOR_VERSION,
                             v[1],
                             0};
      context_ = OSMesaCreateContextAttribs(attribs, nullptr);
      if (context_) return;
    }
    throw reason;
  }
  ~OSMesaImpl() override {
    if (isCurrent()) release();
    OSMesaDestroyContext(context_);
  }
  void makeCurrent() override {
    if (!OSMesaMakeCurrent(context_, buffer_, GL_UNSIGNED_BYTE, kSize, kSize))
      throw Error("OSMesaMakeCurrent failed");
  }
  void release() override { OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0); }
  bool isCurrent() const override { return OSMesaGetCurrentContext() == context_; }
  Api::Loader loader() const override { return &OSMesaGetProcAddress; }

 private:
  static constexpr int kSize = 4;
  OSMesaContext context_ = nullptr;
  unsigned char buffer_[kSize * kSize * 4] = {};
};

std::unique_ptr<Binding> createImpl(Backend backend) {
  switch (backend) {
    case Backend::EglDevice:
      return createEglDevice();
    case Backend::EglSurfaceless:
      return createEglSurfaceless();
    case Backend::OSMesa:
      return std::make_unique<OSMesaImpl>();
    case Backend::Auto:
      break;
  }
  throw std::string("no backend");
}

/// Backends Auto tries, honouring BLORT_GL.
std::vector<Backend> candidates(Backend preferred) {
  if (preferred == Backend::Auto) {
    const char* env = std::getenv("BLORT_GL");
    if (env && *env) preferred = parseBackend(env);
  }
  if (preferred != Backend::Auto) return {preferred};
  return {Backend::EglDevice, Backend::EglSurfaceless, Backend::OSMesa};
}

}  // namespace

struct Context::Impl {
  std::unique_ptr<Binding> binding;
};

Backend parseBackend(const std::string& name) {
  if (name == "auto") return Backend::Auto;
  if (name == "egl-device") return Backend::EglDevice;
  if (name == "egl-surfaceless") return Backend::EglSurfaceless;
  if (name == "osmesa") return Backend::OSMesa;
  throw Error("unknown GL backend '" + name +
              "' (expected auto, egl-device, egl-surfaceless or osmesa)");
}

std::string backendName(Backend backend) {
  switch (backend) {
    case Backend::Auto:
      return "auto";
    case Backend::EglDevice:
      return "egl-device";
    case Backend::EglSurfaceless:
      return "egl-surfaceless";
    case Backend::OSMesa:
      return "osmesa";
  }
  return "unknown";
}

std::unique_ptr<Context> Context::create(Backend preferred) {
  std::string failures;
  for (Backend backend : candidates(preferred)) {
    std::string reason;
    try {
      std::unique_ptr<Context> context(
          new Context(std::make_unique<Impl>(Impl{createImpl(backend)}), backend));
      context->load();
      return context;
    } catch (const std::string& r) {
      reason = r;
    } catch (const std::exception& e) {
      reason = e.what();
    }
    failures += (failures.empty() ? "" : "; ") + backendName(backend) + ": " + reason;
  }
  throw Error("cannot create an OpenGL 4.3+ core context: " + failures);
}

Context::Context(std::unique_ptr<Impl> impl, Backend backend)
    : impl_(std::move(impl)), backend_(backend) {}

Context::~Context() = default;

void Context::load() {
  ScopedCurrent current(*this);
  api_ = Api::load(impl_->binding->loader());
  if (api_.major_version < 4 || (api_.major_version == 4 && api_.minor_version < 3))
    throw Error("context is OpenGL " + std::to_string(api_.major_version) + "." +
                std::to_string(api_.minor_version) + ", blort needs 4.3");
  auto str = [&](GLenum name) {
    const auto* s = reinterpret_cast<const char*>(api_.GetString(name));
    return std::string(s ? s : "");
  };
  renderer_ = str(GL_RENDERER);
  version_ = str(GL_VERSION);
}

void Context::makeCurrent() { impl_->binding->makeCurrent(); }
void Context::release() { impl_->binding->release(); }
bool Context::isCurrent() const { return impl_->binding->isCurrent(); }

bool Context::isSoftware() const {
  for (const char* name : {"llvmpipe", "softpipe", "swrast", "Software Rasterizer"})
    if (renderer_.find(name) != std::string::npos) return true;
  return false;
}

}  // namespace blort::gl
