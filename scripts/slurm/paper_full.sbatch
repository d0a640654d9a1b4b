#!/usr/bin/env bash
# The paper-scale sweep (8 strategies x 20 seeds x 200 episodes, CartPole-v0; scripts/paper_full.sh)
# as a Slurm job array: SHARDS tasks of one core each share one output folder (every run is
# claimed by one task; a task that dies frees its runs for a resubmitted task), then one aggregate
# job, started only when every task succeeded, writes aggregate.csv, summary.md and the figures.
# From the root of a built checkout (scripts/build.sh) on the cluster's login node:
#   bash scripts/slurm/paper_full.sbatch [out folder on a shared file system] [extra paper_cartpole flags]
# submits both jobs. Each array task runs this file again under Slurm, where SLURM_ARRAY_TASK_ID
# is set and --shard defaults from SLURM_ARRAY_TASK_ID/_MIN/_COUNT. SHARDS, SEEDS and EPISODES
# come from the environment (defaults 32, 20, 200), AR_MAIN the binary (default
# build/experiments/paper_cartpole); edit the #SBATCH lines for your cluster.
# docs/cluster.md: how long it takes, what a failed task leaves, how to resubmit.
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
  [ -x "${main[0]}" ] || { echo "paper_full.sbatch: ${main[0]} is missing; build first (bash scripts/build.sh)" >&2; exit 2; }
  case "$SHARDS" in '' | *[!0-9]* | 0) echo "paper_full.sbatch: SHARDS=$SHARDS is invalid; expected a count >= 1" >&2; exit 2 ;; esac
  # afterok: the aggregation starts only when every task exited 0; after a failed task,
  # resubmit the array (complete runs are kept) and the aggregate job.
  array=$(sbatch --parsable --array=0-$((SHARDS - 1)) "$0" "$out" "$@")
  aggregate=$(sbatch --parsable --dependency=afterok:"${array%%;*}" --job-name=ar-paper-aggregate --cpus-per-task=1 \
    --time=00:15:00 --output="slurm-%j-aggregate.out" --wrap "$(printf '%q ' "${main[@]}" --aggregate-only)")
  echo "submitted array ${array%%;*} ($SHARDS tasks) and aggregate job ${aggregate%%;*} into $out"
  exit 0
fi
# An array task: one run at a time, no figures (the aggregate job draws them).
exec "${main[@]}" --jobs 1 --no-plots
