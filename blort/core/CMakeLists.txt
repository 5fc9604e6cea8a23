file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(blort_core STATIC ${sources})
target_include_directories(blort_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(blort_core PUBLIC Eigen3::Eigen ${OpenCV_LIBS} PRIVATE assimp::assimp)
target_include_directories(blort_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
