#!/usr/bin/env bash
# Issue 15 part 2 / 4c: ground-truth calibration (docs/calibration.md). For each env and its agent,
# MC dropout and bootstrap ensembles (f and V, E = 5): 5 seeds trained with the paper's adaptive
# rule, snapshots at 4 episodes, each calibrated from M = 256 replay start states over H = 10 model
# steps (K = 10) against the true env. Resumable: rerun after a kill (each main resumes its folder;
# --checkpoint-every 5 resumes runs mid-way). Then the tables of docs/calibration.md and a copy of
# every folder's outputs (without the agent snapshots; the per-pair CSV and the training runs'
# episodes.csv packed) in docs/results/calibration.
#   scripts/calibration.sh [out root, default runs/calibration] [config names...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/calibration}"
shift || true
bash scripts/build.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
common=(--seeds 5 --jobs 2 --starts 256 --horizon 10 --checkpoint-every 5 --log-level warn)
declare -A args=(
  [vlearning_CartPole-v1_dropout]="--agent vlearning --env CartPole-v1 --episodes 100 --at 10,25,50,100"
  [vlearning_CartPole-v1_ensemble]="--agent vlearning --env CartPole-v1 --episodes 100 --at 10,25,50,100 --uncertainty ensemble:e=5 --value-uncertainty ensemble:e=5"
  [dynaq_Acrobot-v1_dropout]="--agent dynaq --env Acrobot-v1 --model-hidden 32 --episodes 100 --at 10,25,50,100"
  [dynaq_Acrobot-v1_ensemble]="--agent dynaq --env Acrobot-v1 --model-hidden 32 --episodes 100 --at 10,25,50,100 --uncertainty ensemble:e=5 --value-uncertainty ensemble:e=5"
  [ddpg_Pendulum-v1_dropout]="--agent ddpg --env Pendulum-v1 --episodes 60 --at 5,15,30,60"
  [ddpg_Pendulum-v1_ensemble]="--agent ddpg --env Pendulum-v1 --episodes 60 --at 5,15,30,60 --uncertainty ensemble:e=5 --value-uncertainty ensemble:e=5"
)
order=(vlearning_CartPole-v1_dropout vlearning_CartPole-v1_ensemble dynaq_Acrobot-v1_dropout dynaq_Acrobot-v1_ensemble
       ddpg_Pendulum-v1_dropout ddpg_Pendulum-v1_ensemble)
[ $# -gt 0 ] && order=("$@")
for name in "${order[@]}"; do
  [ -n "${args[$name]:-}" ] || { echo "calibration.sh: configuration '$name' is unknown; expected one of ${!args[*]}" >&2; exit 2; }
done
for name in "${order[@]}"; do
  start=$(date +%s)
  # Exit 1: some training runs diverged; the tables hold the others (the log names them).
  rc=0
  # shellcheck disable=SC2086
  build/experiments/calibrate_rollout ${args[$name]} "${common[@]}" --out "$out/$name" > /dev/null || rc=$?
  [ "$rc" -le 1 ] || exit "$rc"
  echo "$name: $(( $(date +%s) - start )) s, exit $rc (commit $(git rev-parse --short HEAD), $(date -u +%FT%TZ))" | tee -a "$out/$name/invocations.txt"
  dest="docs/results/calibration/$name"
  mkdir -p "$dest"
  cp "$out/$name"/{config.txt,summary.md,invocations.txt} "$out/$name"/calibration_{steps,rows,bins,summary,horizons}.csv "$out/$name"/*.png "$dest/"
  tar cJf "$dest/calibration_pairs.csv.tar.xz" -C "$out/$name" calibration_pairs.csv
  (cd "$out/$name" && find . -name episodes.csv | sort | tar cJf "$root/$dest/episodes.tar.xz" -T -)
done
/usr/bin/python3 experiments/calibration_report.py docs/results/calibration > docs/results/calibration/report.md
/usr/bin/python3 experiments/calibration_report.py --fill docs/calibration.md docs/results/calibration
echo "calibration.sh: tables in docs/results/calibration/report.md and docs/calibration.md"
