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
# Mesa's llvmpipe keeps some allocations for the process lifetime; those are not ours.
export LSAN_OPTIONS="suppressions=$root/tests/lsan.supp:print_suppressions=0"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
cd "$build"
ctest --output-on-failure -j2 --timeout 900 "$@"
