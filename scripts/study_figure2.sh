#!/usr/bin/env bash
# Issue 15 part 4b: the hypothesis of docs/results.md for normalized adaptive's late dips on
# CartPole-v0 (the paper's setting, 20 seeds x 200 episodes): one full Adam step of the
# simulated V update on a handful of selected transitions, rather than a noisy value divisor.
# Every run logs the diagnostics of episodes.csv (mean_sim_trained: simulated transitions per
# update; value_divisor and mean_value_variance: the divisor and the raw var_V separately;
# policy_change: the greedy policy's change per episode on 256 fixed probe states; mean_novelty
# and mean_real_novelty: distance of the simulated and of the real s' trained on to the nearest
# of 512 replay states, in replay standard deviations).
# Arms, one folder each (the switches are global flags, not strategy keys):
#   base/          none, fixed1, adaptive, adaptive:norm=running (a moving-average divisor),
#                  adaptive:norm=replay-rownoise (the PyTorch peer's divisor, with MC noise),
#                  adaptive:freeze=5000 (the replay divisor frozen after env step 5000, by when
#                  the paper-scale runs reach the 200 ceiling; docs/results.md)
#   sim_min16/     adaptive, --sim-update min:n=16 (skip the update below 16 transitions)
#   sim_weight/    adaptive, --sim-update weight (loss x picked / N_rollout)
#   fixed1_ns8/    fixed1, --rollout-samples 8 (a handful of simulated transitions, no rule)
#   fixed1_ns4/    fixed1, --rollout-samples 4
# The hypothesis predicts: sim_min16 and sim_weight remove the dips of adaptive (its last-40
# return rises to none's); fixed1 with 8 or 4 samples dips like the short-horizon adaptive seeds;
# the divisor variants (running, replay-rownoise, frozen) do not matter; adaptive's policy
# changes most in the episodes whose updates trained on few simulated transitions. Resumable (checkpoints every 10 episodes); the binary is
# pinned in <out>/.bin as in scripts/study_cartpole_v1.sh. Statistics: <out>/all/statistics.md.
#   scripts/study_figure2.sh [out, default runs/study_figure2] [SEEDS, default 20]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
paper_study_setup study_figure2.sh "${1:-runs/study_figure2}" "${2:-20}" CartPole-v0 200
out="$study_out"

# Blocks of 10 seeds (the last may be smaller), every arm per block, so a stop leaves the arms
# at the same seeds.
for ((n = 10; n < seeds + 10; n += 10)); do
  (( n > seeds )) && n=$seeds
  study_run base "$n" none,fixed1,adaptive,adaptive:norm=running,adaptive:norm=replay-rownoise,adaptive:freeze=5000
  study_run sim_min16 "$n" adaptive --sim-update min:n=16
  study_run sim_weight "$n" adaptive --sim-update weight
  study_run fixed1_ns8 "$n" fixed1 --rollout-samples 8
  study_run fixed1_ns4 "$n" fixed1 --rollout-samples 4
done

link_arms "$out" base base sim_min16 sim_weight fixed1_ns8 fixed1_ns4
window=$((episodes < 10 ? episodes : 10))
/usr/bin/python3 experiments/strategy_differences.py "$out/all" --report --threshold 195 --window "$window" --detect 5 \
  --write "$out/all" --pairs "none:adaptive,adaptive@sim_min16:adaptive,adaptive@sim_weight:adaptive,\
adaptive:norm=running:adaptive,adaptive:norm=replay-rownoise:adaptive,adaptive:freeze=5000:adaptive,\
fixed1:fixed1@fixed1_ns8,fixed1:fixed1@fixed1_ns4" > /dev/null
echo "study_figure2.sh: statistics in $out/all/statistics.md"
