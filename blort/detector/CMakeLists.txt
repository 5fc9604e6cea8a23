# Basic-shape detection: edges -> segments/arcs -> incremental search-line grouping -> cuboids,
# cylinders, cones -> 3D models on the ground plane;
# DetectAndTrack starts a blort::Tracker track for every detected shape.
add_library(blort_detector STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/primitives.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/grouping.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/lifting.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/detector.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/detect_and_track.cpp)
target_link_libraries(blort_detector PUBLIC blort_core blort_tracker ${OpenCV_LIBS})
