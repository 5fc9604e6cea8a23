# Benchmarks and peer runners (see README, "Benchmarks and accuracy").

# ---- blort_visp_peer: ViSP vpMbGenericTracker peer (optional) ----
# Benchmark-only: links ViSP (and, through it, OpenCV) and none of blort's libraries, so it
# builds even when the rest of the tree does not.
find_package(VISP QUIET COMPONENTS visp_core visp_io visp_mbt)
if(VISP_FOUND)
  add_executable(blort_visp_peer visp_peer.cpp)
  # ViSP's imported targets carry their include dirs and OpenCV/LAPACK/... link deps.
  target_link_libraries(blort_visp_peer PRIVATE ${VISP_LIBRARIES})
  # ViSP's own headers live under the multiarch include dir; mark them SYSTEM so their
  # warnings do not trip -Wall -Wextra (-Werror).
  target_include_directories(blort_visp_peer SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
  target_compile_features(blort_visp_peer PRIVATE cxx_std_17)
  message(STATUS "blort: ViSP ${VISP_VERSION} found, building blort_visp_peer")
else()
  message(STATUS "blort: ViSP not found, skipping blort_visp_peer (install libvisp-dev to build it)")
endif()

# ---- blort_eval: accuracy/speed evaluation on a suite of generated RBOT-like sequences ----
# Renders boxes and cylinders (all variants, 0.35-0.8 m) once per sequence, tracks them with one
# or more tracker configs (YAML) and prints success rates / errors / ms per frame.
add_executable(blort_eval eval_sequences.cpp)
target_link_libraries(blort_eval PRIVATE blort::blort)

# ---- blort_detect_bench: basic-shape detector on generated playground scenes ----
# Table-1-style TP/FP/FN at budgets 150..600 ms, lifting errors, detection-rate plot.
add_executable(blort_detect_bench detect_playground.cpp ${PROJECT_SOURCE_DIR}/tests/support/playground.cpp)
target_link_libraries(blort_detect_bench PRIVATE blort::blort)
target_include_directories(blort_detect_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)

# ---- blort_rapid_peer: OpenCV contrib rapid (RAPID / OLS / GOS silhouette trackers) peer ----
# Benchmark-only (the library never links opencv_rapid); skipped where the module is missing.
# The top-level find_package(OpenCV) already imported every installed module as a target.
if(TARGET opencv_rapid)
  add_executable(blort_rapid_peer rapid_peer.cpp)
  target_link_libraries(blort_rapid_peer PRIVATE blort_core opencv_rapid opencv_calib3d opencv_videoio)
  message(STATUS "blort: OpenCV rapid module found, building blort_rapid_peer")
else()
  message(STATUS "blort: OpenCV rapid module not found, skipping blort_rapid_peer "
                 "(install libopencv-contrib-dev to build it)")
endif()

# ---- blort_compare_poses / blort_peer_prep: helpers of benchmarks/peers.sh ----
# compare_poses: success / median errors against ground truth and projected-corner deviation
# between two trackers; peer_prep: shared models (OBJ + ViSP .cao), ViSP XML and .pos inputs.
add_executable(blort_compare_poses compare_poses.cpp)
target_link_libraries(blort_compare_poses PRIVATE blort_core)
add_executable(blort_peer_prep peer_prep.cpp)
target_link_libraries(blort_peer_prep PRIVATE blort_synth blort_core)
if(BLORT_BUILD_TESTS)
  enable_testing()  # the top level enables testing only after this directory is added
  # Known answer: see benchmarks/testdata/README (4 of 5 frames present, 2 within 5 cm / 5 deg;
  # a reference shifted 1 cm sideways at 0.5 m with f = 600 px moves every corner 12 px).
  set(_td ${CMAKE_CURRENT_SOURCE_DIR}/testdata)
  add_test(NAME compare_poses_known_answer
           COMMAND blort_compare_poses --est ${_td}/compare_est.csv --gt ${_td}/compare_gt.csv
                   --ref ${_td}/compare_ref.csv --model ${_td}/square.cao --camera ${_td}/camera.yaml)
  set_tests_properties(compare_poses_known_answer PROPERTIES PASS_REGULAR_EXPRESSION
    "frames=5 matched=4 success=0\\.4000 median_t_mm=10\\.00 median_r_deg=0\\.00 corner_px=12\\.00 corner_frames=4 corner_skipped=0")
endif()

# ---- blort_recognition_bench: BLORT Table I style recognition rates and times ----
# Learns 8 rendered objects (boxes and cylinders with different textures) from turntable views,
# recognises them at two distances and two light levels (10 images each) and runs the ViSP cube
# experiment (learn frames 0-99 with the tracker, recognise 100-217, compare with the tracker).
add_executable(blort_recognition_bench recognition_table.cpp)
target_link_libraries(blort_recognition_bench PRIVATE blort_recognizer blort_synth)
