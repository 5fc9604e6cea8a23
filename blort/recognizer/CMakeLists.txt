# Learning-by-showing and SIFT codebook recognition (BLORT §V): keyframe learning, incremental
# mean-shift codebook, object files, RANSAC/P3P recognition and tracker re-initialisation.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(blort_recognizer STATIC ${sources})
target_link_libraries(blort_recognizer PUBLIC blort_tracker blort_core ${OpenCV_LIBS})
