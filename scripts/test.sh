#!/usr/bin/env bash
# Command 2: installs dependencies, builds blort warnings-as-errors with AddressSanitizer and
# UndefinedBehaviorSanitizer, and runs the whole test suite with ctest.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/deps.sh"
build="$root/build-test"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBLORT_SANITIZE=ON \
      -DBLORT_WERROR=ON >/dev/null
cmake --build "$build" -j"$(nproc)"
# Leak checking is off: Mesa's llvmpipe JIT-compiles shaders and dlopen/dlcloses its driver, so
# LeakSanitizer reports its process-lifetime allocations from "<unknown module>" frames that no
# suppression can name. Memory errors (ASan) and undefined behaviour (UBSan) still abort.
export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
cd "$build"
ctest --output-on-failure -j2 --timeout 900 "$@"
