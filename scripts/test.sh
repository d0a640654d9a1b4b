#!/usr/bin/env bash
# README command 2 (and .ci/run): install missing packages, build, run every test through ctest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
start=$(date +%s)
bash scripts/build.sh
# One torch thread per test process; tests run two at a time on the two cores.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
ctest --test-dir build --output-on-failure -j "$(nproc 2>/dev/null || echo 2)"
# The unit tests and fuzz drivers again under ASan + UBSan (build-asan/).
bash scripts/sanitize.sh
echo "test.sh: done in $(( $(date +%s) - start )) s"
