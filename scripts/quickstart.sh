#!/usr/bin/env bash
# README command 1: install missing packages, build (Release), run the main experiment at its
# small default scale. Extra arguments go to the experiment main.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/build.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
./build/experiments/paper_cartpole --out runs/paper_cartpole "$@"
