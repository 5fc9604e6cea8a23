// Real off-screen GL contexts: backend selection, function loading, program helpers and
// several contexts rendering concurrently from separate threads.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "blort/core/error.h"
#include "blort/gl/context.h"
#include "blort/gl/program.h"

namespace blort::gl {
namespace {

const char* kFullscreenVert = R"(#version 430 core
void main() {
  // One triangle covering the whole viewport.
  vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID >> 1) * 4 - 1));
  gl_Position = vec4(p, 0.0, 1.0);
})";
const char* kColourFrag = R"(#version 430 core
uniform vec4 u_colour;
out vec4 out_colour;
void main() { out_colour = u_colour; })";

/// Draws a full-viewport triangle of `rgba` (0..255) into a w x h RGBA8 framebuffer object and
/// returns the pixels read back.
std::vector<unsigned char> drawSolid(const Api& gl, int w, int h, const int rgba[4]) {
  Program program =
      Program::fromSources(gl, {{GL_VERTEX_SHADER, "fullscreen.vert", kFullscreenVert},
                                {GL_FRAGMENT_SHADER, "colour.frag", kColourFrag}});
  Texture target(gl);
  gl.BindTexture(GL_TEXTURE_2D, target.id());
  gl.TexStorage2D(GL_TEXTURE_2D, 1, GL_RGBA8, w, h);
  Framebuffer fbo(gl);
  gl.BindFramebuffer(GL_FRAMEBUFFER, fbo.id());
  gl.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, target.id(), 0);
  EXPECT_EQ(gl.CheckFramebufferStatus(GL_FRAMEBUFFER), GLenum(GL_FRAMEBUFFER_COMPLETE));
  VertexArray vao(gl);
  gl.Viewport(0, 0, w, h);
  gl.ClearColor(0, 0, 0, 0);
  gl.Clear(GL_COLOR_BUFFER_BIT);
  program.set("u_colour",
              Eigen::Vector4f(rgba[0] / 255.f, rgba[1] / 255.f, rgba[2] / 255.f, rgba[3] / 255.f));
  program.use();
  gl.BindVertexArray(vao.id());
  gl.DrawArrays(GL_TRIANGLES, 0, 3);
  std::vector<unsigned char> pixels(static_cast<size_t>(w * h * 4));
  gl.PixelStorei(GL_PACK_ALIGNMENT, 1);
  gl.ReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, pixels.data());
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
  gl.BindVertexArray(0);
  checkGlError(gl, "drawSolid");
  return pixels;
}

bool allPixelsAre(const std::vector<unsigned char>& pixels, const int rgba[4]) {
  for (size_t i = 0; i < pixels.size(); ++i)
    if (pixels[i] != rgba[i % 4]) return false;
  return true;
}

std::unique_ptr<Context> createOrSkipReason(Backend backend, std::string& reason) {
  try {
    return Context::create(backend);
  } catch (const Error& e) {
    reason = e.what();
    return nullptr;
  }
}

TEST(GlContext, ParsesBackendNames) {
  for (Backend b : {Backend::Auto, Backend::EglDevice, Backend::EglSurfaceless, Backend::OSMesa})
    EXPECT_EQ(parseBackend(backendName(b)), b);
  EXPECT_THROW(parseBackend("glx"), Error);
  EXPECT_THROW(parseBackend(""), Error);
}

TEST(GlContext, AutoCreatesWorkingContext) {
  auto context = Context::create();
  ASSERT_TRUE(context);
  EXPECT_FALSE(context->renderer().empty());
  EXPECT_FALSE(context->version().empty());
  EXPECT_FALSE(context->isCurrent());  // create() leaves no context current
  ScopedCurrent current(*context);
  EXPECT_TRUE(context->isCurrent());
  const Api& gl = context->api();
  EXPECT_TRUE(gl.major_version > 4 || (gl.major_version == 4 && gl.minor_version >= 3));
  std::cout << "[ auto ] " << backendName(context->backend()) << ": " << context->renderer()
            << " | " << context->version() << (context->isSoftware() ? " (software)" : "") << "\n";
  const int magenta[4] = {255, 0, 255, 255};
  EXPECT_TRUE(allPixelsAre(drawSolid(gl, 17, 9, magenta), magenta));
}

TEST(GlContext, EnvironmentSelectsBackend) {
  const char* old = std::getenv("BLORT_GL");
  const std::string saved = old ? old : "";
  setenv("BLORT_GL", "no-such-backend", 1);
  EXPECT_THROW(Context::create(), Error);
  setenv("BLORT_GL", "osmesa", 1);
  std::string reason;
  auto context = createOrSkipReason(Backend::Auto, reason);
  if (old)
    setenv("BLORT_GL", saved.c_str(), 1);
  else
    unsetenv("BLORT_GL");
  ASSERT_TRUE(context) << reason;
  EXPECT_EQ(context->backend(), Backend::OSMesa);
}

class GlBackend : public ::testing::TestWithParam<Backend> {};

TEST_P(GlBackend, CreatesContextAndRenders) {
  std::string reason;
  auto context = createOrSkipReason(GetParam(), reason);
  // Only the EGL device platform may legitimately be missing (no GPU / no device extension);
  // Mesa's surfaceless EGL and OSMesa are part of the supported platform.
  if (!context && GetParam() == Backend::EglDevice) GTEST_SKIP() << "egl-device: " << reason;
  ASSERT_TRUE(context) << reason;
  EXPECT_EQ(context->backend(), GetParam());
  EXPECT_FALSE(context->renderer().empty());
  std::cout << "[ " << backendName(GetParam()) << " ] " << context->renderer() << " | "
            << context->version() << "\n";
  ScopedCurrent current(*context);
  const int teal[4] = {0, 128, 128, 255};
  EXPECT_TRUE(allPixelsAre(drawSolid(context->api(), 32, 20, teal), teal));
}

INSTANTIATE_TEST_SUITE_P(AllBackends, GlBackend,
                         ::testing::Values(Backend::EglDevice, Backend::EglSurfaceless,
                                           Backend::OSMesa),
                         [](const auto& info) {
                           std::string n = backendName(info.param);
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

TEST(GlContext, ShaderCompileErrorNamesShader) {
  auto context = Context::create();
  ScopedCurrent current(*context);
  try {
    Program::fromSources(context->api(),
                         {{GL_FRAGMENT_SHADER, "broken.frag", "#version 430 core\nvoid main( {"}});
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.frag"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Program(context->api(), {"no_such_shader.frag.glsl"}), Error);
}

TEST(GlContext, ContextsInSeparateThreadsRenderConcurrently) {
  constexpr int kThreads = 2, kRounds = 20;
  std::vector<std::string> failures(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([t, &failures] {
      try {
        auto context = Context::create();
        ScopedCurrent current(*context);
        for (int round = 0; round < kRounds; ++round) {
          const int rgba[4] = {40 + 100 * t, round * 10, 200 - 100 * t, 255};
          if (!allPixelsAre(drawSolid(context->api(), 64, 48, rgba), rgba))
            failures[t] = "wrong pixels in round " + std::to_string(round);
        }
      } catch (const std::exception& e) {
        failures[t] = e.what();
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(failures[t], "") << "thread " << t;
}

TEST(GlContext, ContextMovesBetweenThreads) {
  auto context = Context::create();
  const int red[4] = {255, 0, 0, 255};
  bool ok = false;
  std::thread([&] {
    ScopedCurrent current(*context);
    ok = allPixelsAre(drawSolid(context->api(), 8, 8, red), red);
  }).join();
  EXPECT_TRUE(ok);
  ScopedCurrent current(*context);
  EXPECT_TRUE(allPixelsAre(drawSolid(context->api(), 8, 8, red), red));
}

}  // namespace
}  // namespace blort::gl
