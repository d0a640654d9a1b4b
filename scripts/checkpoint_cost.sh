#!/usr/bin/env bash
# What --checkpoint-every costs: one V-learning run (paper_cartpole, adaptive, seed 0, 100
# episodes, CartPole-v0) without checkpoints and with one after every episode, one after the
# other (one process at a time, so neither slows the other), their wall times, the largest
# checkpoint file seen while the second ran, and whether both runs' results are identical
# (experiments/compare_runs.py: every column but the wall-clock ones).
#   scripts/checkpoint_cost.sh [out root, default runs/checkpoint_cost]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/checkpoint_cost}"
bash scripts/build.sh > /dev/null
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
rm -rf "$out/off" "$out/every1"
common=(--strategies adaptive --seeds 1 --episodes 100 --jobs 1 --no-plots --log-level warn)
t0=$(date +%s%N)
build/experiments/paper_cartpole "${common[@]}" --out "$out/off" > /dev/null
t1=$(date +%s%N)
build/experiments/paper_cartpole "${common[@]}" --checkpoint-every 1 --out "$out/every1" > /dev/null &
pid=$!
largest=0
while kill -0 "$pid" 2> /dev/null; do
  size=$(stat -c %s "$out/every1/adaptive/seed_0/checkpoint.pt" 2> /dev/null || echo 0)
  [ "$size" -gt "$largest" ] && largest=$size
  sleep 0.2
done
wait "$pid"
t2=$(date +%s%N)
steps=$(/usr/bin/python3 -c "import csv,sys; print(sum(int(r['length']) for r in csv.DictReader(open(sys.argv[1]))))" "$out/off/adaptive/seed_0/episodes.csv")
echo "env steps: $steps"
echo "without checkpoints: $(( (t1 - t0) / 1000000 )) ms"
echo "checkpoint after every episode (99 checkpoints): $(( (t2 - t1) / 1000000 )) ms"
echo "largest checkpoint seen: $largest bytes"
/usr/bin/python3 experiments/compare_runs.py "$out/off" "$out/every1"
