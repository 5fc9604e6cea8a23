find_package(GTest REQUIRED)
include(GoogleTest)
# One executable per test file: tests/test_<name>.cpp -> blort_test_<name>.
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
file(GLOB support_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_library(blort_test_support STATIC ${support_sources})
target_link_libraries(blort_test_support PUBLIC blort::blort GTest::gtest)
target_include_directories(blort_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
foreach(src ${test_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(blort_${name} ${src})
  target_link_libraries(blort_${name} PRIVATE blort_test_support GTest::gtest_main)
  target_compile_definitions(blort_${name} PRIVATE BLORT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(blort_${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "BLORT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()

# The ViSP peer runner (benchmarks/) gives the cube test its reference trajectory, computed in
# the same run.
if(TARGET blort_visp_peer AND TARGET blort_test_visp_cube)
  target_compile_definitions(blort_test_visp_cube PRIVATE
    BLORT_VISP_PEER="$<TARGET_FILE:blort_visp_peer>")
  add_dependencies(blort_test_visp_cube blort_visp_peer)
endif()

# ---- CLI and install tests (tests/test_cli.cpp, tests/install_example_test.cmake) ----
# blort_test_cli runs the built `blort` executable as a subprocess.
if(TARGET blort_test_cli AND TARGET blort_cli)
  target_compile_definitions(blort_test_cli PRIVATE BLORT_CLI_PATH="$<TARGET_FILE:blort_cli>")
  add_dependencies(blort_test_cli blort_cli)
endif()
# Installs this build into a scratch prefix, builds examples/ against it with
# find_package(blort) (same compiler; sanitizer flags when BLORT_SANITIZE) and runs the example.
add_test(NAME install_and_build_example
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_example -DCONFIG=$<CONFIG>
          -DCXX_COMPILER=${CMAKE_CXX_COMPILER} -DSANITIZE=${BLORT_SANITIZE}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/install_example_test.cmake)
set_tests_properties(install_and_build_example PROPERTIES TIMEOUT 600 RUN_SERIAL ON)
