#!/usr/bin/env bash
# Issue 15 part 4b follow-up: small batches or total weight? The simulated-weight test
# (scripts/study_figure2_simweight.sh, seeds 20-39) put adaptive with every simulated loss x 0.53
# (c, the mean weight `--sim-update weight` gave) between adaptive and `weight` in runs at the
# ceiling (7/20 against 1/20 and 13/20; weight - scale c Fisher p 0.11), not settling whether
# `weight` helps by taking the weight off small batches (batch reading) or by lowering the
# simulated gradients' total weight (total-weight reading). This repeats its deciding pair on
# fresh seeds at the size it said was needed. Written down before any of its runs
# (docs/results.md, "Batch or total weight: the deciding pair at 50 seeds"):
#   seeds 40-89, CartPole-v0, 200 episodes, the pinned binary of study_figure2 (62867a0, AVX2
#   cap) and its flags (paper_study_setup), in blocks of 10 seeds for both arms:
#     sim_weight/     adaptive --sim-update weight
#     scale_matched/  adaptive --sim-update scale:x=0.53 (c as written down in that test; not
#                     recomputed)
#   primary: runs whose last 20% is at 200, pair adaptive@sim_weight:adaptive@scale_matched,
#   two-sided Fisher exact, alpha 0.05 (one pair; <out>/all/statistics.md, copied to
#   <out>/statistics.md); the last 20% and AUC (Welch) are secondary; every arm's mean picked / 32
#   is descriptive (<out>/all/picked_weights.txt, copied to <out>/picked_weights.txt).
# The statistics are written only when all 100 runs are complete (a failed run stops them).
#   scripts/study_figure2_batch_weight.sh [out, default runs/study_figure2_batch_weight] [SIMWEIGHT, default runs/study_figure2_simweight]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_figure2_batch_weight}"
simweight="${2:-runs/study_figure2_simweight}"
first=40 c=0.53
# The pin of study_figure2 and its tests: their binary is copied when the simulated-weight test's
# folder holds it, else the commit is built.
pin_binary "$out" paper_cartpole 62867a0c360ecda31e368af2648b7d6d75f9033f "$simweight"
paper_study_setup study_figure2_batch_weight.sh "$out" 50 CartPole-v0 200

for ((n = 10; n <= seeds; n += 10)); do
  study_run sim_weight "$n" adaptive --first-seed "$first" --sim-update weight
  study_run scale_matched "$n" adaptive --first-seed "$first" --sim-update "scale:x=$c"
done

for a in sim_weight/adaptive scale_matched/adaptive; do
  need_runs study_figure2_batch_weight.sh "$out/$a" "$first" "$seeds" "all $seeds runs complete before the statistics"
done
rm -rf "$out/all"
link_arms "$out" none sim_weight scale_matched
window=$((episodes < 10 ? episodes : 10))
/usr/bin/python3 experiments/strategy_differences.py "$out/all" --report --threshold 195 --window "$window" --detect 5 \
  --ceiling 200 --write "$out/all" --pairs "adaptive@sim_weight:adaptive@scale_matched" > /dev/null
# Descriptive: each arm's own mean weight per learning step, picked / 32 (scale c's applied weight
# is c on the steps with an update and 0 on the rest).
for a in adaptive@sim_weight adaptive@scale_matched; do
  echo "$a: $(/usr/bin/python3 experiments/matched_horizon.py "$out/all/$a" "$seeds" 2 --first-seed "$first" \
    --column mean_sim_trained --divide 32 2> /dev/null || echo n/a) mean picked / 32"
done > "$out/all/picked_weights.txt"
# Copies outside all/; the last tells the queue on any machine that the test is finished.
keep_copies "$out" picked_weights.txt=all/picked_weights.txt statistics.md=all/statistics.md
echo "study_figure2_batch_weight.sh: statistics in $out/statistics.md"
