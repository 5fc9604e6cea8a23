cmake_minimum_required(VERSION 3.20)
project(blort VERSION 0.1.0 LANGUAGES CXX C)

# blort: headless render-and-compare 6-DoF object tracking (BLORT reimplementation).
# Modules under blort/ are built in dependency order; a module links only the ones below it:
#   core (geometry, camera, mesh) -> gl (contexts, renderer) -> imgproc (edges)
#   -> tracker (likelihood, particle filter) -> synth -> recognizer (SIFT codebook learning,
#   recognition, re-initialisation) | detector (basic shapes by perceptual grouping, lifted to
#   3D on the ground plane) -> cli

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(BLORT_BUILD_TESTS "Build the tests" ON)
option(BLORT_BUILD_BENCHMARKS "Build the benchmarks (ViSP peer optional)" ON)
option(BLORT_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(BLORT_WERROR "Treat warnings as errors" OFF)

add_compile_options(-Wall -Wextra)
if(BLORT_WERROR)
  add_compile_options(-Werror)
endif()
if(BLORT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d features2d video)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(assimp REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS EGL)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)

include(cmake/EmbedShaders.cmake)

add_subdirectory(blort/core)
add_subdirectory(blort/gl)
add_subdirectory(blort/imgproc)
add_subdirectory(blort/tracker)
add_subdirectory(blort/synth)
add_subdirectory(blort/recognizer)
add_subdirectory(blort/detector)

# The umbrella target users link: blort::blort.
add_library(blort INTERFACE)
target_link_libraries(blort INTERFACE blort_detector blort_recognizer blort_synth blort_tracker blort_imgproc blort_gl blort_core)
add_library(blort::blort ALIAS blort)

add_subdirectory(blort/cli)

if(BLORT_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(BLORT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---- install + package config (find_package(blort)) ----
install(TARGETS blort blort_core blort_gl blort_imgproc blort_tracker blort_synth blort_recognizer blort_detector EXPORT blortTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY blort/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/blort
        FILES_MATCHING PATTERN "*.h" PATTERN "cli" EXCLUDE)
install(EXPORT blortTargets NAMESPACE blort:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/blort)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/blortConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/blortConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/blort)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/blortConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/blortConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/blortConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/blort)
install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/blort/models)
