#!/usr/bin/env bash
# Command 1: installs dependencies, builds blort (Release) and runs the main job on bundled
# defaults: generates a textured box sequence, tracks it, prints fps and accuracy and writes
# blort-demo/poses.csv and blort-demo/overlay.mp4.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/deps.sh"
cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release -DBLORT_BUILD_TESTS=OFF >/dev/null
cmake --build "$root/build" -j"$(nproc)" --target blort_cli
"$root/build/blort/cli/blort" demo --out "${BLORT_DEMO_OUT:-$root/blort-demo}" "$@"
