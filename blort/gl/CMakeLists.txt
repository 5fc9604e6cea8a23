file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
blort_embed_shaders(${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
add_library(blort_gl STATIC ${sources} ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
target_link_libraries(blort_gl PUBLIC blort_core PRIVATE OpenGL::EGL PkgConfig::OSMESA)
