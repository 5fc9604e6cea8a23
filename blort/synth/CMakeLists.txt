# Synthetic test sequences with ground truth (tests, benchmarks, `blort generate`).
add_library(blort_synth STATIC ${CMAKE_CURRENT_SOURCE_DIR}/sequence.cpp)
target_link_libraries(blort_synth PUBLIC blort_gl blort_core ${OpenCV_LIBS})
