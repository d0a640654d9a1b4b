#!/usr/bin/env bash
# Issue 15 part 4b, the next test of the mechanism study (scripts/study_mechanism_v1.sh,
# docs/results.md): on CartPole-v1 fixed1 loses to none whatever its simulated batch (2, 8 or
# 32 transitions per update), and adaptive recovers in proportion to how many simulated updates
# it skips or shrinks. The hypothesis it left: what harms V is the simulated Adam steps' size
# and number, not their batch. This keeps the batch and the number of steps of fixed1 and scales
# only the simulated loss (--sim-update scale:x=F). V-learning, CartPole-v1, 100 episodes,
# --preset defaults, 10 seeds (0-9), the mechanism study's diagnostics. Arms, one folder each:
#   base/            none and fixed1 (V-learning's arithmetic is that of the mechanism study's
#                    pinned binary, so these must equal runs/study_mechanism_v1/base: a check)
#   fixed1_scale50/  fixed1, --sim-update scale:x=0.5
#   fixed1_scale25/  fixed1, --sim-update scale:x=0.25
# The hypothesis predicts fixed1 < scale 0.5 < scale 0.25 <= none in AUC; a flat response
# (scale 0.25 no better than fixed1) refutes it. Resumable (checkpoints every 10 episodes); the
# binary is pinned in <out>/.bin. Statistics: <out>/all/statistics.md.
#   scripts/study_sim_scale_v1.sh [out, default runs/study_sim_scale_v1] [SEEDS, default 10]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
paper_study_setup study_sim_scale_v1.sh "${1:-runs/study_sim_scale_v1}" "${2:-10}" CartPole-v1 100 --preset defaults
out="$study_out"

study_run base "$seeds" none,fixed1
study_run fixed1_scale25 "$seeds" fixed1 --sim-update scale:x=0.25
study_run fixed1_scale50 "$seeds" fixed1 --sim-update scale:x=0.5

link_arms "$out" base base fixed1_scale25 fixed1_scale50
window=$((episodes < 10 ? episodes : 10))
/usr/bin/python3 experiments/strategy_differences.py "$out/all" --report --threshold 475 --window "$window" --detect 25 \
  --write "$out/all" --pairs "fixed1@fixed1_scale25:fixed1,fixed1@fixed1_scale50:fixed1,fixed1:none,\
fixed1@fixed1_scale25:none,fixed1@fixed1_scale50:none" > /dev/null
echo "study_sim_scale_v1.sh: statistics in $out/all/statistics.md"
