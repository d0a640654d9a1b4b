#!/usr/bin/env bash
# The paper-scale sweep (8 strategies x 20 seeds x 200 episodes, CartPole-v0; scripts/paper_full.sh)
# as a Slurm job array: SHARDS tasks of one core each share one output folder (every run is
# claimed by one task; a task that dies frees its runs for a resubmitted task), then one aggregate
# job, started when every task has ended, writes aggregate.csv and summary.md of what is complete.
# From the root of a built checkout (scripts/build.sh) on the cluster's login node, with bash:
#   bash scripts/slurm/paper_full.sbatch [out folder on a shared file system] [extra paper_cartpole flags]
# submits both jobs. Each array task runs this file again under Slurm, where SLURM_ARRAY_TASK_ID
# is set and --shard defaults from SLURM_ARRAY_TASK_ID/_MIN/_MAX/_COUNT. SHARDS, SEEDS and
# EPISODES come from the environment (defaults 32, 20, 200), AR_MAIN the binary (default
# build/experiments/paper_cartpole); the tasks get them with --export=ALL. Edit the #SBATCH lines
# for your cluster. docs/cluster.md: how long it takes, what a failed task leaves, how to resubmit.
#SBATCH --job-name=ar-paper-full
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
SHARDS="${SHARDS:-32}" SEEDS="${SEEDS:-20}" EPISODES="${EPISODES:-200}"
out="${1:-runs/paper_cartpole_20x200}"
shift || true
main=("${AR_MAIN:-build/experiments/paper_cartpole}" --seeds "$SEEDS" --episodes "$EPISODES" --out "$out" "$@")
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 SHARDS SEEDS EPISODES

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  fail() { echo "paper_full.sbatch: $*" >&2; exit 2; }
  [ -z "${SLURM_JOB_ID:-}" ] || fail "run it with bash on the login node (it submits the jobs itself), not with sbatch"
  for v in SHARDS SEEDS EPISODES; do
    [[ "${!v}" =~ ^[1-9][0-9]{0,6}$ ]] || fail "$v=${!v} is invalid; expected an integer in [1, 9999999]"
  done
  case "$out" in -*) fail "out folder '$out' starts with '-'; expected a folder (flags go after it)" ;; esac
  [ -x "${main[0]}" ] || fail "${main[0]} is missing; build first (bash scripts/build.sh)"
  # afterany: the aggregation runs when every task has ended, however it ended; it writes what
  # is complete, lists what is missing and exits 1 if anything is (resubmit then: complete runs
  # are kept, only the rest runs).
  array=$(sbatch --parsable --export=ALL --array=0-$((SHARDS - 1)) "$0" "$out" "$@")
  aggregate=$(sbatch --parsable --export=ALL --dependency=afterany:"${array%%;*}" --job-name=ar-paper-aggregate \
    --cpus-per-task=1 --time=00:15:00 --output="slurm-%j-aggregate.out" \
    --wrap "$(printf '%q ' "${main[@]}" --aggregate-only --no-plots)")
  echo "submitted array ${array%%;*} ($SHARDS tasks) and aggregate job ${aggregate%%;*} into $out"
  exit 0
fi
# An array task: one run at a time, no figures (draw them later with --aggregate-only where gnuplot is).
exec "${main[@]}" --jobs 1 --no-plots
