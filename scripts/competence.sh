#!/usr/bin/env bash
# Issue 15 part 5, first look: are the no-rollout baselines competent at the budgets the docs use?
# Each agent's `none` strategy at 10 seeds with greedy evaluation (5 episodes after every 10th
# training episode, a separately seeded env; evaluations.csv per run). Resumable (each main
# resumes its folder). Then per-seed final greedy returns against the criteria of
# docs/results.md ("Competence of the baselines").
#   scripts/competence.sh [out root, default runs/competence]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/competence}"
bash scripts/build.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
common=(--strategies none --seeds 10 --eval-every 10 --eval-episodes 5 --jobs 2 --no-plots --log-level warn)
start=$(date +%s)
build/experiments/compare_agents --agent vlearning --env CartPole-v1 --episodes 100 --out "$out/vlearning_CartPole-v1" "${common[@]}" > /dev/null
build/experiments/compare_agents --agent dynaq --env CartPole-v1 --episodes 100 --out "$out/dynaq_CartPole-v1" "${common[@]}" > /dev/null
build/experiments/compare_agents --agent dynaq --env Acrobot-v1 --episodes 100 --out "$out/dynaq_Acrobot-v1" "${common[@]}" > /dev/null
build/experiments/compare_agents --agent ddpg --env Pendulum-v1 --episodes 60 --out "$out/ddpg_Pendulum-v1" "${common[@]}" > /dev/null
echo "competence.sh: runs done in $(( $(date +%s) - start )) s"
/usr/bin/python3 experiments/competence_table.py "$out" vlearning_CartPole-v1=475 dynaq_CartPole-v1=475 \
  dynaq_Acrobot-v1=-100 ddpg_Pendulum-v1=-200
