file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(blort_imgproc STATIC ${sources})
target_link_libraries(blort_imgproc PUBLIC blort_gl blort_core PRIVATE OpenMP::OpenMP_CXX)
