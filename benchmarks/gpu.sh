#!/usr/bin/env bash
# The GPU run, in one go, on an NVIDIA machine (e.g. one lent through the `device` tool):
# builds blort (Release, tests on), checks that EGL gives the NVIDIA device platform, runs the
# GPU-relevant tests (GL contexts, renderer, GL likelihoods against the reference and the CPU
# backend, GL-backend tracking) and `blort bench` through both GL paths (the compute-shader
# sample evaluation, the default on a GPU, and the tile atlas), and writes
# everything to OUT_DIR (default gpu-out/): gpu.md (the tables for README.md and
# docs/tracker-measurements.md), bench.csv, fig10.png, tests.log.
#
#   benchmarks/gpu.sh [OUT_DIR]
#
# Needs the Debian packages of scripts/deps.sh (installed when apt-get works) and NVIDIA's EGL
# vendor library (libEGL_nvidia, found through glvnd). Where glvnd does not find it, set
# __EGL_VENDOR_LIBRARY_FILENAMES to NVIDIA's 10_nvidia.json (this script tries the usual places).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="$(mkdir -p "${1:-$root/gpu-out}" && cd "${1:-$root/gpu-out}" && pwd)"
build="$root/build-gpu"

if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then "$root/scripts/deps.sh" || true; fi
if [ -z "${__EGL_VENDOR_LIBRARY_FILENAMES:-}" ]; then
  for f in /usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json \
           /usr/share/glvnd/egl_vendor.d/10_nvidia.json; do
    if [ -f "$f" ]; then export __EGL_VENDOR_LIBRARY_FILENAMES="$f"; break; fi
  done
fi
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader > "$out/gpu.txt" 2>&1 || true

cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DBLORT_BUILD_TESTS=ON >/dev/null
cmake --build "$build" -j"$(nproc)" --target blort_cli blort_test_gl_context blort_test_renderer \
  blort_test_likelihood blort_test_tracking
blort="$build/blort/cli/blort"

# The device platform must be what the run uses; fail loudly rather than benchmark llvmpipe.
export BLORT_GL=egl-device
{
  echo "# blort GPU run ($(date -u +%F))"
  echo
  echo "GPU: $(cat "$out/gpu.txt")"
  echo
  (cd "$build" && ctest -R 'GlContext|Renderer|Likelihood|GlBackend|GlSample' --output-on-failure) \
    > "$out/tests.log" 2>&1 && echo "GPU tests: passed (tests.log)" || echo "GPU tests: FAILED (see tests.log)"
  echo
  echo "## blort bench --gl-backend egl-device (default backend: gl-samples on a GPU)"
  echo
  "$blort" bench --gl-backend egl-device --frames 150 --csv "$out/bench.csv" \
    --plot "$out/fig10.png" --plot-particles 50,100,200,400,800,1600 --memory-frames 10000 --schedule 10
  echo
  echo "## blort bench --backend gl (the tile atlas, with the CPU edge alignment)"
  echo
  "$blort" bench --backend gl --gl-backend egl-device --frames 150 --objects box,scene \
    --recognition-frames 0
  echo
  # The atlas path finishes with the CPU backend's edge alignment by default (a CPU edge
  # extraction and one more representative render per frame); without it, the pure GPU path.
  printf '%%YAML:1.0\n---\nalign_iterations: 0\n' > "$out/no-align.yaml"
  echo "## blort bench --backend gl, align_iterations 0 (GPU only, no CPU alignment)"
  echo
  "$blort" bench --backend gl --gl-backend egl-device --frames 150 --objects box,scene \
    --config "$out/no-align.yaml" --recognition-frames 0
  echo
  echo "## blort bench --backend cpu (the CPU likelihood on this machine's cores)"
  echo
  "$blort" bench --backend cpu --objects box,scene --frames 150 --recognition-frames 0
  echo
} 2>"$out/progress.log" | tee "$out/gpu.md"
echo "gpu.sh: results in $out" >&2
