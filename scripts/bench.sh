#!/usr/bin/env bash
# Installs what is missing (including Debian's python3-torch for the PyTorch peer), builds, and
# measures bench_vlearning against the peer side by side (docs/performance.md), then runs the
# microbenchmarks. Takes about 8 minutes on the 2-core machine.
#   scripts/bench.sh [--repeats N] [--steps N]   (passed to experiments/perf_compare.py)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/deps.sh --peer
bash scripts/build.sh
peer="${AR_PEER:-$root/../shared/peers/vlearn_peer.py}"
if [ ! -f "$peer" ]; then
  echo "bench: the peer '$peer' does not exist; set AR_PEER to the path of vlearn_peer.py" >&2
  exit 2
fi
mkdir -p runs
python3 experiments/perf_compare.py --bench build/experiments/bench_vlearning --peer "$peer" \
  --out runs/perf_compare.json "$@"
OPENBLAS_NUM_THREADS=1 build/experiments/bench_micro
