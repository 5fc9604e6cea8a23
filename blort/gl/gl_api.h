#pragma once
// Table of OpenGL 4.5 core entry points, loaded at run time through the context's
// proc-address function (eglGetProcAddress / OSMesaGetProcAddress). blort never links GL
// symbols directly: libOSMesa, for one, does not export the 4.5 direct-state-access functions.
#include <GL/glcorearb.h>

#include <string>

namespace blort::gl {

// X(function-pointer typedef, name without the "gl" prefix) for every entry point in Api.
// Add new functions here; loading and the missing-function check follow automatically.
// Functions of GL <= 4.3 (always required):
#define BLORT_GL_FUNCTIONS(X)                                                \
  X(PFNGLGETERRORPROC, GetError)                                             \
  X(PFNGLGETSTRINGPROC, GetString)                                           \
  X(PFNGLGETSTRINGIPROC, GetStringi)                                         \
  X(PFNGLGETINTEGERVPROC, GetIntegerv)                                       \
  X(PFNGLGETINTEGER64VPROC, GetInteger64v)                                   \
  X(PFNGLGETFLOATVPROC, GetFloatv)                                           \
  X(PFNGLGETBOOLEANVPROC, GetBooleanv)                                       \
  X(PFNGLGETINTEGERI_VPROC, GetIntegeri_v)                                   \
  X(PFNGLISENABLEDPROC, IsEnabled)                                           \
  X(PFNGLFINISHPROC, Finish)                                                 \
  X(PFNGLFLUSHPROC, Flush)                                                   \
  X(PFNGLENABLEPROC, Enable)                                                 \
  X(PFNGLDISABLEPROC, Disable)                                               \
  X(PFNGLENABLEIPROC, Enablei)                                               \
  X(PFNGLDISABLEIPROC, Disablei)                                             \
  X(PFNGLVIEWPORTPROC, Viewport)                                             \
  X(PFNGLSCISSORPROC, Scissor)                                               \
  X(PFNGLDEPTHFUNCPROC, DepthFunc)                                           \
  X(PFNGLDEPTHMASKPROC, DepthMask)                                           \
  X(PFNGLDEPTHRANGEPROC, DepthRange)                                         \
  X(PFNGLCLEARDEPTHPROC, ClearDepth)                                         \
  X(PFNGLCLEARCOLORPROC, ClearColor)                                         \
  X(PFNGLCLEARSTENCILPROC, ClearStencil)                                     \
  X(PFNGLCLEARPROC, Clear)                                                   \
  X(PFNGLCLEARBUFFERIVPROC, ClearBufferiv)                                   \
  X(PFNGLCLEARBUFFERUIVPROC, ClearBufferuiv)                                 \
  X(PFNGLCLEARBUFFERFVPROC, ClearBufferfv)                                   \
  X(PFNGLCLEARBUFFERFIPROC, ClearBufferfi)                                   \
  X(PFNGLBLENDFUNCPROC, BlendFunc)                                           \
  X(PFNGLBLENDFUNCSEPARATEPROC, BlendFuncSeparate)                           \
  X(PFNGLBLENDEQUATIONPROC, BlendEquation)                                   \
  X(PFNGLCOLORMASKPROC, ColorMask)                                           \
  X(PFNGLCOLORMASKIPROC, ColorMaski)                                         \
  X(PFNGLCULLFACEPROC, CullFace)                                             \
  X(PFNGLFRONTFACEPROC, FrontFace)                                           \
  X(PFNGLPOLYGONMODEPROC, PolygonMode)                                       \
  X(PFNGLPOLYGONOFFSETPROC, PolygonOffset)                                   \
  X(PFNGLLINEWIDTHPROC, LineWidth)                                           \
  X(PFNGLPOINTSIZEPROC, PointSize)                                           \
  X(PFNGLPIXELSTOREIPROC, PixelStorei)                                       \
  X(PFNGLREADPIXELSPROC, ReadPixels)                                         \
  X(PFNGLREADBUFFERPROC, ReadBuffer)                                         \
  X(PFNGLDRAWBUFFERPROC, DrawBuffer)                                         \
  X(PFNGLDRAWBUFFERSPROC, DrawBuffers)                                       \
  X(PFNGLHINTPROC, Hint)                                                     \
  X(PFNGLGENBUFFERSPROC, GenBuffers)                                         \
  X(PFNGLDELETEBUFFERSPROC, DeleteBuffers)                                   \
  X(PFNGLBINDBUFFERPROC, BindBuffer)                                         \
  X(PFNGLBINDBUFFERBASEPROC, BindBufferBase)                                 \
  X(PFNGLBINDBUFFERRANGEPROC, BindBufferRange)                               \
  X(PFNGLBUFFERDATAPROC, BufferData)                                         \
  X(PFNGLBUFFERSUBDATAPROC, BufferSubData)                                   \
  X(PFNGLGETBUFFERSUBDATAPROC, GetBufferSubData)                             \
  X(PFNGLMAPBUFFERPROC, MapBuffer)                                           \
  X(PFNGLMAPBUFFERRANGEPROC, MapBufferRange)                                 \
  X(PFNGLUNMAPBUFFERPROC, UnmapBuffer)                                       \
  X(PFNGLFLUSHMAPPEDBUFFERRANGEPROC, FlushMappedBufferRange)                 \
  X(PFNGLCOPYBUFFERSUBDATAPROC, CopyBufferSubData)                           \
  X(PFNGLCLEARBUFFERDATAPROC, ClearBufferData)                               \
  X(PFNGLCLEARBUFFERSUBDATAPROC, ClearBufferSubData)                         \
  X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)                               \
  X(PFNGLDELETEVERTEXARRAYSPROC, DeleteVertexArrays)                         \
  X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray)                               \
  X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray)               \
  X(PFNGLDISABLEVERTEXATTRIBARRAYPROC, DisableVertexAttribArray)             \
  X(PFNGLVERTEXATTRIBPOINTERPROC, VertexAttribPointer)                       \
  X(PFNGLVERTEXATTRIBIPOINTERPROC, VertexAttribIPointer)                     \
  X(PFNGLVERTEXATTRIBDIVISORPROC, VertexAttribDivisor)                       \
  X(PFNGLVERTEXATTRIB1FPROC, VertexAttrib1f)                                 \
  X(PFNGLVERTEXATTRIB4FPROC, VertexAttrib4f)                                 \
  X(PFNGLDRAWARRAYSPROC, DrawArrays)                                         \
  X(PFNGLDRAWELEMENTSPROC, DrawElements)                                     \
  X(PFNGLDRAWARRAYSINSTANCEDPROC, DrawArraysInstanced)                       \
  X(PFNGLDRAWELEMENTSINSTANCEDPROC, DrawElementsInstanced)                   \
  X(PFNGLDRAWELEMENTSBASEVERTEXPROC, DrawElementsBaseVertex)                 \
  X(PFNGLMULTIDRAWARRAYSPROC, MultiDrawArrays)                               \
  X(PFNGLDRAWRANGEELEMENTSPROC, DrawRangeElements)                           \
  X(PFNGLGENTEXTURESPROC, GenTextures)                                       \
  X(PFNGLDELETETEXTURESPROC, DeleteTextures)                                 \
  X(PFNGLBINDTEXTUREPROC, BindTexture)                                       \
  X(PFNGLACTIVETEXTUREPROC, ActiveTexture)                                   \
  X(PFNGLTEXIMAGE2DPROC, TexImage2D)                                         \
  X(PFNGLTEXIMAGE3DPROC, TexImage3D)                                         \
  X(PFNGLTEXSUBIMAGE2DPROC, TexSubImage2D)                                   \
  X(PFNGLTEXSUBIMAGE3DPROC, TexSubImage3D)                                   \
  X(PFNGLTEXSTORAGE2DPROC, TexStorage2D)                                     \
  X(PFNGLTEXSTORAGE3DPROC, TexStorage3D)                                     \
  X(PFNGLTEXPARAMETERIPROC, TexParameteri)                                   \
  X(PFNGLTEXPARAMETERFPROC, TexParameterf)                                   \
  X(PFNGLTEXPARAMETERFVPROC, TexParameterfv)                                 \
  X(PFNGLTEXPARAMETERIVPROC, TexParameteriv)                                 \
  X(PFNGLGETTEXIMAGEPROC, GetTexImage)                                       \
  X(PFNGLGETTEXLEVELPARAMETERIVPROC, GetTexLevelParameteriv)                 \
  X(PFNGLGENERATEMIPMAPPROC, GenerateMipmap)                                 \
  X(PFNGLCOPYTEXSUBIMAGE2DPROC, CopyTexSubImage2D)                           \
  X(PFNGLTEXBUFFERPROC, TexBuffer)                                           \
  X(PFNGLGENSAMPLERSPROC, GenSamplers)                                       \
  X(PFNGLDELETESAMPLERSPROC, DeleteSamplers)                                 \
  X(PFNGLBINDSAMPLERPROC, BindSampler)                                       \
  X(PFNGLSAMPLERPARAMETERIPROC, SamplerParameteri)                           \
  X(PFNGLSAMPLERPARAMETERFPROC, SamplerParameterf)                           \
  X(PFNGLGENFRAMEBUFFERSPROC, GenFramebuffers)                               \
  X(PFNGLDELETEFRAMEBUFFERSPROC, DeleteFramebuffers)                         \
  X(PFNGLBINDFRAMEBUFFERPROC, BindFramebuffer)                               \
  X(PFNGLFRAMEBUFFERTEXTURE2DPROC, FramebufferTexture2D)                     \
  X(PFNGLFRAMEBUFFERTEXTUREPROC, FramebufferTexture)                         \
  X(PFNGLFRAMEBUFFERTEXTURELAYERPROC, FramebufferTextureLayer)               \
  X(PFNGLFRAMEBUFFERRENDERBUFFERPROC, FramebufferRenderbuffer)               \
  X(PFNGLCHECKFRAMEBUFFERSTATUSPROC, CheckFramebufferStatus)                 \
  X(PFNGLBLITFRAMEBUFFERPROC, BlitFramebuffer)                               \
  X(PFNGLGENRENDERBUFFERSPROC, GenRenderbuffers)                             \
  X(PFNGLDELETERENDERBUFFERSPROC, DeleteRenderbuffers)                       \
  X(PFNGLBINDRENDERBUFFERPROC, BindRenderbuffer)                             \
  X(PFNGLRENDERBUFFERSTORAGEPROC, RenderbufferStorage)                       \
  X(PFNGLRENDERBUFFERSTORAGEMULTISAMPLEPROC, RenderbufferStorageMultisample) \
  X(PFNGLCREATESHADERPROC, CreateShader)                                     \
  X(PFNGLDELETESHADERPROC, DeleteShader)                                     \
  X(PFNGLSHADERSOURCEPROC, ShaderSource)                                     \
  X(PFNGLCOMPILESHADERPROC, CompileShader)                                   \
  X(PFNGLGETSHADERIVPROC, GetShaderiv)                                       \
  X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)                             \
  X(PFNGLATTACHSHADERPROC, AttachShader)                                     \
  X(PFNGLDETACHSHADERPROC, DetachShader)                                     \
  X(PFNGLCREATEPROGRAMPROC, CreateProgram)                                   \
  X(PFNGLDELETEPROGRAMPROC, DeleteProgram)                                   \
  X(PFNGLLINKPROGRAMPROC, LinkProgram)                                       \
  X(PFNGLUSEPROGRAMPROC, UseProgram)                                         \
  X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                                     \
  X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)                           \
  X(PFNGLVALIDATEPROGRAMPROC, ValidateProgram)                               \
  X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)                         \
  X(PFNGLGETATTRIBLOCATIONPROC, GetAttribLocation)                           \
  X(PFNGLBINDATTRIBLOCATIONPROC, BindAttribLocation)                         \
  X(PFNGLGETUNIFORMBLOCKINDEXPROC, GetUniformBlockIndex)                     \
  X(PFNGLUNIFORMBLOCKBINDINGPROC, UniformBlockBinding)                       \
  X(PFNGLGETPROGRAMRESOURCEINDEXPROC, GetProgramResourceIndex)               \
  X(PFNGLSHADERSTORAGEBLOCKBINDINGPROC, ShaderStorageBlockBinding)           \
  X(PFNGLGETPROGRAMRESOURCELOCATIONPROC, GetProgramResourceLocation)         \
  X(PFNGLUNIFORM1IPROC, Uniform1i)                                           \
  X(PFNGLUNIFORM2IPROC, Uniform2i)                                           \
  X(PFNGLUNIFORM3IPROC, Uniform3i)                                           \
  X(PFNGLUNIFORM4IPROC, Uniform4i)                                           \
  X(PFNGLUNIFORM1UIPROC, Uniform1ui)                                         \
  X(PFNGLUNIFORM2UIPROC, Uniform2ui)                                         \
  X(PFNGLUNIFORM1FPROC, Uniform1f)                                           \
  X(PFNGLUNIFORM2FPROC, Uniform2f)                                           \
  X(PFNGLUNIFORM3FPROC, Uniform3f)                                           \
  X(PFNGLUNIFORM4FPROC, Uniform4f)                                           \
  X(PFNGLUNIFORM1IVPROC, Uniform1iv)                                         \
  X(PFNGLUNIFORM1FVPROC, Uniform1fv)                                         \
  X(PFNGLUNIFORM2FVPROC, Uniform2fv)                                         \
  X(PFNGLUNIFORM3FVPROC, Uniform3fv)                                         \
  X(PFNGLUNIFORM4FVPROC, Uniform4fv)                                         \
  X(PFNGLUNIFORM1UIVPROC, Uniform1uiv)                                       \
  X(PFNGLUNIFORMMATRIX3FVPROC, UniformMatrix3fv)                             \
  X(PFNGLUNIFORMMATRIX4FVPROC, UniformMatrix4fv)                             \
  X(PFNGLUNIFORMMATRIX3X4FVPROC, UniformMatrix3x4fv)                         \
  X(PFNGLUNIFORMMATRIX4X3FVPROC, UniformMatrix4x3fv)                         \
  X(PFNGLPROGRAMUNIFORM1IPROC, ProgramUniform1i)                             \
  X(PFNGLPROGRAMUNIFORM1FPROC, ProgramUniform1f)                             \
  X(PFNGLPROGRAMUNIFORM2FPROC, ProgramUniform2f)                             \
  X(PFNGLPROGRAMUNIFORM3FPROC, ProgramUniform3f)                             \
  X(PFNGLPROGRAMUNIFORM4FPROC, ProgramUniform4f)                             \
  X(PFNGLPROGRAMUNIFORMMATRIX4FVPROC, ProgramUniformMatrix4fv)               \
  X(PFNGLPROGRAMUNIFORMMATRIX3FVPROC, ProgramUniformMatrix3fv)               \
  X(PFNGLPROGRAMUNIFORM1UIPROC, ProgramUniform1ui)                           \
  X(PFNGLPROGRAMUNIFORM2IPROC, ProgramUniform2i)                             \
  X(PFNGLPROGRAMUNIFORM4IPROC, ProgramUniform4i)                             \
  X(PFNGLPROGRAMUNIFORM1FVPROC, ProgramUniform1fv)                           \
  X(PFNGLPROGRAMUNIFORM1IVPROC, ProgramUniform1iv)                           \
  X(PFNGLDISPATCHCOMPUTEPROC, DispatchCompute)                               \
  X(PFNGLDISPATCHCOMPUTEINDIRECTPROC, DispatchComputeIndirect)               \
  X(PFNGLMEMORYBARRIERPROC, MemoryBarrier)                                   \
  X(PFNGLBINDIMAGETEXTUREPROC, BindImageTexture)                             \
  X(PFNGLFENCESYNCPROC, FenceSync)                                           \
  X(PFNGLCLIENTWAITSYNCPROC, ClientWaitSync)                                 \
  X(PFNGLWAITSYNCPROC, WaitSync)                                             \
  X(PFNGLDELETESYNCPROC, DeleteSync)                                         \
  X(PFNGLGETSYNCIVPROC, GetSynciv)                                           \
  X(PFNGLGENQUERIESPROC, GenQueries)                                         \
  X(PFNGLDELETEQUERIESPROC, DeleteQueries)                                   \
  X(PFNGLBEGINQUERYPROC, BeginQuery)                                         \
  X(PFNGLENDQUERYPROC, EndQuery)                                             \
  X(PFNGLQUERYCOUNTERPROC, QueryCounter)                                     \
  X(PFNGLGETQUERYOBJECTIVPROC, GetQueryObjectiv)                             \
  X(PFNGLGETQUERYOBJECTUI64VPROC, GetQueryObjectui64v)                       \
  X(PFNGLDEBUGMESSAGECALLBACKPROC, DebugMessageCallback)                     \
  X(PFNGLDEBUGMESSAGECONTROLPROC, DebugMessageControl)                       \
  X(PFNGLOBJECTLABELPROC, ObjectLabel)

// GL 4.4 / 4.5 functions (direct state access, immutable buffers, texture clears): required only
// when the context reports GL >= 4.5, otherwise left null where the loader does not know them.
#define BLORT_GL_FUNCTIONS_45(X)                                         \
  X(PFNGLCREATEBUFFERSPROC, CreateBuffers)                               \
  X(PFNGLNAMEDBUFFERSTORAGEPROC, NamedBufferStorage)                     \
  X(PFNGLNAMEDBUFFERDATAPROC, NamedBufferData)                           \
  X(PFNGLNAMEDBUFFERSUBDATAPROC, NamedBufferSubData)                     \
  X(PFNGLGETNAMEDBUFFERSUBDATAPROC, GetNamedBufferSubData)               \
  X(PFNGLMAPNAMEDBUFFERRANGEPROC, MapNamedBufferRange)                   \
  X(PFNGLUNMAPNAMEDBUFFERPROC, UnmapNamedBuffer)                         \
  X(PFNGLCLEARNAMEDBUFFERDATAPROC, ClearNamedBufferData)                 \
  X(PFNGLCOPYNAMEDBUFFERSUBDATAPROC, CopyNamedBufferSubData)             \
  X(PFNGLBUFFERSTORAGEPROC, BufferStorage)                               \
  X(PFNGLCREATEVERTEXARRAYSPROC, CreateVertexArrays)                     \
  X(PFNGLENABLEVERTEXARRAYATTRIBPROC, EnableVertexArrayAttrib)           \
  X(PFNGLVERTEXARRAYVERTEXBUFFERPROC, VertexArrayVertexBuffer)           \
  X(PFNGLVERTEXARRAYATTRIBFORMATPROC, VertexArrayAttribFormat)           \
  X(PFNGLVERTEXARRAYATTRIBIFORMATPROC, VertexArrayAttribIFormat)         \
  X(PFNGLVERTEXARRAYATTRIBBINDINGPROC, VertexArrayAttribBinding)         \
  X(PFNGLVERTEXARRAYELEMENTBUFFERPROC, VertexArrayElementBuffer)         \
  X(PFNGLVERTEXARRAYBINDINGDIVISORPROC, VertexArrayBindingDivisor)       \
  X(PFNGLCREATETEXTURESPROC, CreateTextures)                             \
  X(PFNGLTEXTURESTORAGE2DPROC, TextureStorage2D)                         \
  X(PFNGLTEXTURESTORAGE3DPROC, TextureStorage3D)                         \
  X(PFNGLTEXTURESUBIMAGE2DPROC, TextureSubImage2D)                       \
  X(PFNGLTEXTURESUBIMAGE3DPROC, TextureSubImage3D)                       \
  X(PFNGLTEXTUREPARAMETERIPROC, TextureParameteri)                       \
  X(PFNGLTEXTUREPARAMETERFPROC, TextureParameterf)                       \
  X(PFNGLGENERATETEXTUREMIPMAPPROC, GenerateTextureMipmap)               \
  X(PFNGLBINDTEXTUREUNITPROC, BindTextureUnit)                           \
  X(PFNGLGETTEXTUREIMAGEPROC, GetTextureImage)                           \
  X(PFNGLGETTEXTURESUBIMAGEPROC, GetTextureSubImage)                     \
  X(PFNGLCLEARTEXIMAGEPROC, ClearTexImage)                               \
  X(PFNGLCLEARTEXSUBIMAGEPROC, ClearTexSubImage)                         \
  X(PFNGLTEXTUREBUFFERPROC, TextureBuffer)                               \
  X(PFNGLCREATEFRAMEBUFFERSPROC, CreateFramebuffers)                     \
  X(PFNGLNAMEDFRAMEBUFFERTEXTUREPROC, NamedFramebufferTexture)           \
  X(PFNGLNAMEDFRAMEBUFFERRENDERBUFFERPROC, NamedFramebufferRenderbuffer) \
  X(PFNGLNAMEDFRAMEBUFFERDRAWBUFFERSPROC, NamedFramebufferDrawBuffers)   \
  X(PFNGLNAMEDFRAMEBUFFERREADBUFFERPROC, NamedFramebufferReadBuffer)     \
  X(PFNGLCHECKNAMEDFRAMEBUFFERSTATUSPROC, CheckNamedFramebufferStatus)   \
  X(PFNGLBLITNAMEDFRAMEBUFFERPROC, BlitNamedFramebuffer)                 \
  X(PFNGLCLEARNAMEDFRAMEBUFFERIVPROC, ClearNamedFramebufferiv)           \
  X(PFNGLCLEARNAMEDFRAMEBUFFERFVPROC, ClearNamedFramebufferfv)           \
  X(PFNGLCLEARNAMEDFRAMEBUFFERUIVPROC, ClearNamedFramebufferuiv)         \
  X(PFNGLCREATERENDERBUFFERSPROC, CreateRenderbuffers)                   \
  X(PFNGLNAMEDRENDERBUFFERSTORAGEPROC, NamedRenderbufferStorage)

/// Function table of one GL context. Members are named like the GL functions without their
/// "gl" prefix: api.BindBuffer(GL_ARRAY_BUFFER, b) calls glBindBuffer. Entry points dispatch to
/// the context current on the calling thread, so a table may be used from any thread on which
/// its context is current.
struct Api {
#define BLORT_GL_DECLARE(type, name) type name = nullptr;
  BLORT_GL_FUNCTIONS(BLORT_GL_DECLARE)
  BLORT_GL_FUNCTIONS_45(BLORT_GL_DECLARE)
#undef BLORT_GL_DECLARE

  /// GL version of the context the table was loaded for (e.g. 4 and 5), set by load().
  int major_version = 0, minor_version = 0;
  /// True for GL >= 4.5: the direct-state-access members (Create*, Named*, Texture*) work.
  bool hasDirectStateAccess() const {
    return major_version > 4 || (major_version == 4 && minor_version >= 5);
  }

  /// Resolves a GL function name ("glGenBuffers") to its address, or nullptr; the signature of
  /// eglGetProcAddress and OSMesaGetProcAddress.
  using Proc = void (*)();
  using Loader = Proc (*)(const char* name);
  /// Fills every member through loader, then reads GL_VERSION (the context must be current).
  /// Throws blort::Error naming all functions the loader could not resolve.
  static Api load(Loader loader);
};

}  // namespace blort::gl
