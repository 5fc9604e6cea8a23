# Standalone example project: builds against an installed blort.
#   cmake -S examples -B build-example -DCMAKE_PREFIX_PATH=/path/to/blort/prefix
#   cmake --build build-example
cmake_minimum_required(VERSION 3.20)
project(blort_examples LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(blort REQUIRED)

add_executable(track_video track_video.cpp)
target_link_libraries(track_video PRIVATE blort::blort)
