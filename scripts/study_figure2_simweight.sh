#!/usr/bin/env bash
# Issue 15 part 4b, the simulated-weight test on CartPole-v0. The Figure 2 confirmatory test
# (scripts/study_figure2_confirm.sh, seeds 20-39) showed that changing adaptive's simulated V
# update on small kept sets (`--sim-update min:n=16`, or `weight`: loss x picked / 32) removes
# its late shortfall. It did not say why. Two readings (docs/results.md, "Simulated-weight test",
# written down before any of this script's runs):
#   batch reading: the harm comes from updates on a handful of picked transitions, each of which
#     then carries a large share of the update; `weight` gives every simulated transition the
#     same share, 1/32, whatever the batch;
#   total-weight reading: the harm comes from how much the simulated gradients weigh in V's
#     updates (one Adam shares its moments between the real-batch and the simulated steps), and
#     `weight` helps because it lowers that weight on average.
# This script separates them with one arm: adaptive `--sim-update scale:x=c`, c the mean weight
# `weight` gave on the confirmatory seeds (experiments/matched_horizon.py on its weight arm's
# mean_sim_trained / 32, computed once into <out>/matched_weight.txt by matched_value). Both then weigh the
# simulated gradients the same on average; only `weight` takes the weight off the small batches.
#   seeds 20-39, CartPole-v0, 200 episodes, the pinned binary of study_figure2 (62867a0, AVX2 cap);
#   new arms: adaptive --sim-update scale:x=c; fixed1; fixed1 --sim-update scale:x=0.25;
#   adaptive's and `weight`'s runs are the confirmatory test's (the same seeds, binary and flags),
#   read from CONFIRM (default runs/study_figure2_confirm), whose 60 runs of those three arms
#   (none, adaptive, weight) must all be there, and c must come out as the 0.53 written down;
#   primary: runs whose last 20% is at 200, pairs adaptive@sim_weight:adaptive@scale_matched and
#   adaptive@scale_matched:adaptive, two-sided Fisher exact, Holm over the 2 pairs
#   (<out>/all/statistics.md);
#   a second question, its own test: fixed1@scale025:fixed1 on the same count, Fisher, alpha 0.05
#   (does the CartPole-v1 result that down-weighting fixed1's simulated loss helps hold on v0?;
#   <out>/fixed1/statistics.md).
# Seeds run in blocks of 10 for every arm; the statistics are written only when all runs are
# complete.
#   scripts/study_figure2_simweight.sh [out, default runs/study_figure2_simweight] [CONFIRM, default runs/study_figure2_confirm]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_figure2_simweight}"
confirm="${2:-runs/study_figure2_confirm}"
first=20 seeds=20
# The confirmatory test's runs this test reads (none, adaptive, weight), before anything is written.
for a in base/none base/adaptive sim_weight/adaptive; do
  need_runs study_figure2_simweight.sh "$confirm/$a" "$first" "$seeds" \
    "the confirmatory test's complete runs of seeds 20-39 (scripts/study_queue.sh restore)"
done
# The pin of study_figure2 and of the confirmatory test: their binary is copied when the
# confirmatory test's folder holds it, else the commit is built.
pin_binary "$out" paper_cartpole 62867a0c360ecda31e368af2648b7d6d75f9033f "$confirm"
paper_study_setup study_figure2_simweight.sh "$out" "$seeds" CartPole-v0 200

matched_value "$out/matched_weight.txt" "$confirm/sim_weight/adaptive" "$seeds" 1 --first-seed "$first" \
  --column mean_sim_trained --divide 32
c="$matched"
# The value written down before the runs (docs/results.md): another CONFIRM folder giving
# another c would be another test.
[ "$c" = 0.53 ] || { echo "study_figure2_simweight.sh: c = $c from $confirm; expected 0.53, the value the test was written down with" >&2; exit 2; }

for ((n = 10; n <= seeds; n += 10)); do
  study_run scale_matched "$n" adaptive --first-seed "$first" --sim-update "scale:x=$c"
  study_run base "$n" fixed1 --first-seed "$first"
  study_run scale025 "$n" fixed1 --first-seed "$first" --sim-update scale:x=0.25
done

# The pre-set analysis needs every run: a failed one stops it here (need_runs quotes its FAILED file).
for a in scale_matched/adaptive base/fixed1 scale025/fixed1; do
  need_runs study_figure2_simweight.sh "$out/$a" "$first" "$seeds" "all $seeds runs complete before the statistics"
done
link_arms "$out" base base scale_matched scale025
ln -sfn "$(realpath "$confirm/base/none")" "$out/all/none"
ln -sfn "$(realpath "$confirm/base/adaptive")" "$out/all/adaptive"
ln -sfn "$(realpath "$confirm/sim_weight/adaptive")" "$out/all/adaptive@sim_weight"
window=$((episodes < 10 ? episodes : 10))
stats=(--report --threshold 195 --window "$window" --detect 5 --ceiling 200)
/usr/bin/python3 experiments/strategy_differences.py "$out/all" "${stats[@]}" --write "$out/all" \
  --pairs "adaptive@sim_weight:adaptive@scale_matched,adaptive@scale_matched:adaptive" > /dev/null
mkdir -p "$out/fixed1"
/usr/bin/python3 experiments/strategy_differences.py "$out/all" "${stats[@]}" --write "$out/fixed1" \
  --pairs "fixed1@scale025:fixed1" > /dev/null
# Descriptive: each adaptive arm's own mean weight per learning step, picked / 32 (scale c's
# applied weight is c on the steps with an update and 0 on the rest).
for a in adaptive adaptive@sim_weight adaptive@scale_matched; do
  echo "$a: $(/usr/bin/python3 experiments/matched_horizon.py "$out/all/$a" "$seeds" 2 --first-seed "$first" \
    --column mean_sim_trained --divide 32 2> /dev/null) mean picked / 32"
done > "$out/all/picked_weights.txt"
echo "study_figure2_simweight.sh: statistics in $out/all/statistics.md and $out/fixed1/statistics.md"
