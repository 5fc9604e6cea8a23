# Benchmarks and peer runners (see benchmarks/README).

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
