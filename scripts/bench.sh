#!/usr/bin/env bash
# Installs what is missing (including Debian's python3-torch for the PyTorch peer), builds, and
# measures the headline speed figures of docs/performance.md: bench_vlearning against the peer
# side by side, Dyna-Q and DDPG (bench_agents), the cost curves (bench_cost_curves and its PNG),
# peak RSS against replay capacity, and the microbenchmarks. (The comparisons of two builds,
# experiments/agent_speed.py and rule_costs.py, the op counts and the perf profiles have their
# commands in docs/performance.md.) About 20 minutes on the 2-core machine; run
# it on a quiet machine (nothing else on the cores), or the figures measure the other work too.
# With --sweep first, it then also times the paper-scale sweep whole (scripts/paper_full.sh into a
# new folder, about 90 min more) and compares its 160 runs with the archive's.
#   scripts/bench.sh [--sweep] [--repeats N] [--steps N]   (the rest passed to experiments/perf_compare.py)
# Outputs in runs/bench/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
sweep=0
if [ "${1:-}" = "--sweep" ]; then
  sweep=1
  shift
fi
bash scripts/deps.sh --peer
bash scripts/build.sh
peer="${AR_PEER:-$root/../shared/peers/vlearn_peer.py}"
if [ ! -f "$peer" ]; then
  echo "bench: the peer '$peer' does not exist; set AR_PEER to the path of vlearn_peer.py" >&2
  exit 2
fi
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
out=runs/bench
mkdir -p "$out"
bin=build/experiments

echo "== V-learning against the PyTorch peer"
python3 experiments/perf_compare.py --bench "$bin/bench_vlearning" --peer "$peer" --out "$out/perf_compare.json" "$@"

echo "== Dyna-Q and DDPG: env steps/s and the shares of the Dyna step's phases (3 runs each)"
for r in 1 2 3; do
  "$bin/bench_agents" --agent dynaq --env CartPole-v1 --strategy fixed3 --steps 3000
  "$bin/bench_agents" --agent ddpg --env Pendulum-v1 --strategy fixed3 --steps 3000
done | tee "$out/bench_agents.jsonl"

echo "== Cost curves: K, V's width, N, H, E"
"$bin/bench_cost_curves" --out "$out/cost_curves.csv" | tee "$out/cost_curves.md"
gnuplot -e "data='$out/cost_curves.csv'; out='$out/cost_curves.png'" experiments/plot_cost_curves.gp

echo "== Peak RSS against replay capacity (bench_vlearning fixed5, 1500 steps)"
{
  echo "| capacity | peak RSS MiB |"
  echo "|---|---|"
  for c in 1000 10000 100000 200000 1000000 4000000; do
    rss=$("$bin/bench_vlearning" --strategy fixed --horizon 5 --steps 1500 --capacity "$c" | grep -o '"peak_rss_mb": [0-9.]*' | cut -d' ' -f2) ||
      { echo "bench: bench_vlearning --capacity $c failed" >&2; exit 1; }
    echo "| $c | $rss |"
  done
} | tee "$out/rss_capacity.md"

echo "== Microbenchmarks"
"$bin/bench_micro" | tee "$out/bench_micro.txt"
if [ "$sweep" = 1 ]; then
  echo "== The paper-scale sweep, timed whole (8 strategies x 20 seeds x 200 episodes, CartPole-v0)"
  sw="$out/paper_sweep_$(date -u +%Y%m%dT%H%M%SZ)"
  bash scripts/paper_full.sh "$sw"
  tail -1 "$sw/invocations.txt"
  arch=$(mktemp -d)
  tar -xJf docs/results/paper_cartpole_20x200/episodes.tar.xz -C "$arch"
  /usr/bin/python3 experiments/compare_runs.py "$sw" "$arch" | tail -1
  rm -rf "$arch"
fi
echo "bench: outputs in $out/"
