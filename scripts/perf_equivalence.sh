#!/usr/bin/env bash
# The equivalence check of a speed change (docs/performance.md): short runs of every agent, with
# the kernel caps the studies and the generic build use, written by one compare_agents binary.
# Run it once with the build before the change and once with the build after, then compare:
#   scripts/perf_equivalence.sh <compare_agents binary> <out folder>
#   for d in <out A>/*/; do python3 experiments/compare_runs.py "$d" "<out B>/$(basename "$d")"; done
# A refactor that should not change results must give "0 differ" for every folder.
set -euo pipefail
[ $# -eq 2 ] || { echo "perf_equivalence.sh: expected <compare_agents binary> <out folder>, got $# arguments" >&2; exit 2; }
B=$1
O=$2
[ -x "$B" ] || { echo "perf_equivalence.sh: '$B' is not an executable file; expected a compare_agents binary" >&2; exit 2; }
[ ! -e "$O" ] || { echo "perf_equivalence.sh: '$O' exists; expected a new folder (runs found there would be reused, not redone)" >&2; exit 2; }
mkdir -p "$O"
export OPENBLAS_NUM_THREADS=1
run() {
  local name=$1
  shift
  "$@" --no-plots --out "$O/$name" > "$O/$name.log" 2>&1 || { echo "perf_equivalence.sh: $name failed ($O/$name.log)" >&2; exit 1; }
}
run dynaq "$B" --agent dynaq --env CartPole-v1 --strategies fixed3,adaptive,m2ac --episodes 25 --seeds 2
run dynaq_ens "$B" --agent dynaq --env CartPole-v1 --strategies fixed3 --uncertainty ensemble:e=3 --episodes 15 --seeds 1
run ddpg "$B" --agent ddpg --env Pendulum-v1 --strategies fixed3,steve,adaptive --episodes 12 --seeds 2
run vl "$B" --agent vlearning --env CartPole-v1 --strategies none,fixed5,adaptive,mbpo --episodes 20 --seeds 2
run acro "$B" --agent dynaq:q_hidden=128:q_lr=0.0005 --env Acrobot-v1 --model-hidden 32 --strategies fixed5 --episodes 6 --seeds 1
# libtorch's default kernels and the plain roundings:
AR_KERNEL_ISA=generic run dq "$B" --agent dynaq --env CartPole-v1 --strategies fixed3 --episodes 15 --seeds 1
AR_KERNEL_ISA=generic run dd "$B" --agent ddpg --env Pendulum-v1 --strategies fixed3 --episodes 8 --seeds 1
# the paper preset, two runs at once:
run vp "$B" --agent vlearning --preset paper --env CartPole-v1 --strategies fixed3,adaptive --episodes 15 --seeds 2 --jobs 2
# the studies' cap (scripts/study_lib.sh):
AR_KERNEL_ISA=avx2 OPENBLAS_CORETYPE=Haswell run vl_avx2 "$B" --agent vlearning --env CartPole-v1 --strategies fixed5,adaptive --episodes 15 --seeds 2
echo "perf_equivalence.sh: done, runs in $O"
