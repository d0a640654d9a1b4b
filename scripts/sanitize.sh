#!/usr/bin/env bash
# The unit tests and fuzz drivers under AddressSanitizer + UndefinedBehaviorSanitizer, in
# build-asan/ (experiments off: the mains' end-to-end tests run in the Release build). Called by
# scripts/test.sh after the Release tests. Leaks that libtorch and the runtime keep for the life
# of the process are suppressed by tests/sanitizers/lsan.supp (see its header for what that hides).
#   scripts/sanitize.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
start=$(date +%s)
jobs="$(nproc 2>/dev/null || echo 2)"
# -O1 -g1 (line tables only): full debug info of the torch headers made this build the slowest
# step of CI (RelWithDebInfo's -O2 -g); line tables keep file:line in sanitizer reports.
# The learning checks (label slow) are not built: they are the same code as the unit tests at
# 20x the run time, and they run in the Release build. Each test executable runs as two gtest
# shards rather than a process per TEST (AR_TEST_PER_CASE, cmake/ArHelpers.cmake).
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS="-O1 -g1 -DNDEBUG" \
  -DAR_SANITIZE=address,undefined -DAR_BUILD_EXPERIMENTS=OFF -DAR_SLOW_TESTS=OFF -DAR_TEST_PER_CASE=OFF
cmake --build build-asan -j "$jobs"
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:detect_odr_violation=0"
export LSAN_OPTIONS="suppressions=$root/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
ctest --test-dir build-asan --output-on-failure -j "$jobs" -LE slow
echo "sanitize.sh: done in $(( $(date +%s) - start )) s"
