# Embeds every GLSL file under shaders/ into a generated C++ source so an installed blort
# works from any directory. blort_embed_shaders(<out.cpp>) defines
#   std::string_view blort::gl::embeddedShader(std::string_view file_name)
function(blort_embed_shaders out_cpp)
  file(GLOB shader_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.glsl)
  add_custom_command(
    OUTPUT ${out_cpp}
    COMMAND ${CMAKE_COMMAND} -DOUT=${out_cpp} -DSHADER_DIR=${PROJECT_SOURCE_DIR}/shaders
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedShadersScript.cmake
    DEPENDS ${shader_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedShadersScript.cmake
    COMMENT "Embedding GLSL shaders")
endfunction()
