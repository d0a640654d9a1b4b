#!/usr/bin/env bash
# Issue 15 parts 4a/4b: why adaptive rollout loses on CartPole-v1. The first 10-seed block of
# scripts/study_cartpole_v1.sh found adaptive below none and below a random stop of the same mean
# horizon, its worst seeds being those with the shortest horizons (docs/results.md). This runs
# the ablations of scripts/study_figure2.sh on that setting: V-learning, CartPole-v1, 100
# episodes, --preset defaults, 10 seeds (0-9), every run logging the diagnostics of episodes.csv
# (policy_change on 256 probe states; mean_novelty and mean_real_novelty against 512 replay
# states; mean_sim_trained, value_divisor, mean_value_variance). Arms, one folder each:
#   base/          adaptive (the same runs as the study's adaptive seeds 0-9: V-learning's
#                  arithmetic is that of the study's pinned binary, so their returns must match
#                  runs/study_cartpole_v1/defaults/adaptive, a check of this script),
#                  adaptive:freeze=5000 (the replay divisor frozen after env step 5000),
#                  fixed1, and none (the reference, run last)
#   sim_min16/     adaptive, --sim-update min:n=16 (no update on fewer than 16 transitions)
#   sim_weight/    adaptive, --sim-update weight (loss x picked / N_rollout)
#   fixed1_ns8/    fixed1, --rollout-samples 8 (a handful of simulated transitions, no rule)
#   sim_min4/      adaptive, --sim-update min:n=4 (added later: skips only the tiny updates)
#   fixed1_ns2/    fixed1, --rollout-samples 2 (added later: tiny updates without a rule)
# The simulated-update hypothesis predicts that sim_min16 and sim_weight close most of the gap
# to none (AUC about 390 at these seeds) and that fixed1 with 8 samples falls below fixed1; the
# divisor hypothesis predicts the frozen divisor closes it instead. Resumable (checkpoints every
# 10 episodes); the binary is pinned in <out>/.bin. Statistics: <out>/all/statistics.md.
#   scripts/study_mechanism_v1.sh [out, default runs/study_mechanism_v1] [SEEDS, default 10]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
paper_study_setup study_mechanism_v1.sh "${1:-runs/study_mechanism_v1}" "${2:-10}" CartPole-v1 100 --preset defaults
out="$study_out"

study_run base "$seeds" adaptive,adaptive:freeze=5000,fixed1
study_run sim_min16 "$seeds" adaptive --sim-update min:n=16
study_run sim_weight "$seeds" adaptive --sim-update weight
study_run fixed1_ns8 "$seeds" fixed1 --rollout-samples 8
# none last (added after the study started; its runs are cheap): the reference every arm's gap
# is measured from, the same runs as the study's none seeds (the same check as for adaptive).
study_run base "$seeds" none
# Added after the first 60 runs (docs/results.md, 4b): fixed1 on 8 transitions per update was
# not worse than on 32, so the hypothesis now is that the harm comes from the adaptive rule's
# updates on 1-4 transitions. It predicts that skipping only those (min:n=4) recovers most of
# what min:n=16 recovers, and that fixed1 on 2 transitions per update falls below fixed1.
study_run sim_min4 "$seeds" adaptive --sim-update min:n=4
study_run fixed1_ns2 "$seeds" fixed1 --rollout-samples 2

link_arms "$out" base base sim_min16 sim_weight fixed1_ns8 sim_min4 fixed1_ns2
window=$((episodes < 10 ? episodes : 10))
/usr/bin/python3 experiments/strategy_differences.py "$out/all" --report --threshold 475 --window "$window" --detect 25 \
  --write "$out/all" --pairs "adaptive@sim_min16:adaptive,adaptive@sim_weight:adaptive,adaptive:freeze=5000:adaptive,\
fixed1@fixed1_ns8:fixed1,adaptive:none,adaptive@sim_min16:none,adaptive@sim_weight:none,adaptive:freeze=5000:none,\
adaptive@sim_min4:adaptive,fixed1@fixed1_ns2:fixed1" > /dev/null
echo "study_mechanism_v1.sh: statistics in $out/all/statistics.md"
