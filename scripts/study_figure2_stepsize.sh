#!/usr/bin/env bash
# Issue 15 part 4b, the step-size test on CartPole-v0. The Figure 2 confirmatory test
# (scripts/study_figure2_confirm.sh, seeds 20-39) showed that changing adaptive's simulated V
# update on small kept sets (skipping it below 16, or weighting its loss by kept / 32) removes
# its late shortfall; it did not say which property of the update harms, its batch or the size
# of its Adam step. This test, written down before any of its runs (docs/results.md, "Step-size
# test"), changes only the step size: `--sim-update scale:x=0.25` weights every simulated loss
# by 0.25 whatever the batch.
#   seeds 20-39, CartPole-v0, 200 episodes, the pinned binary of study_figure2 (62867a0, AVX2
#   cap); new arms: adaptive --sim-update scale:x=0.25, fixed1, fixed1 --sim-update
#   scale:x=0.25; adaptive's and none's runs are the confirmatory test's (the same seeds and
#   binary), read from CONFIRM (default runs/study_figure2_confirm), whose 40 runs must be there;
#   primary: runs whose last 20% is at 200, pairs adaptive@scale025:adaptive and
#   fixed1@scale025:fixed1, two-sided Fisher exact, Holm over the 2 pairs
#   (strategy_differences.py --ceiling 200); prediction: each scaled arm has more;
#   secondary: Welch on the last 20% and on AUC, the same 2 pairs, Holm over them;
#   descriptive, no prediction: adaptive@scale025 against the confirmatory test's min16 and
#   weight arms (<out>/descriptive/statistics.md).
# Seeds run in blocks of 10 for every arm; the statistics are written only when all runs are
# complete: <out>/all/statistics.md.
#   scripts/study_figure2_stepsize.sh [out, default runs/study_figure2_stepsize] [CONFIRM, default runs/study_figure2_confirm]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_figure2_stepsize}"
confirm="${2:-runs/study_figure2_confirm}"
first=20 seeds=20
# The confirmatory test's arms this test compares with: all 20 seeds of each, before any run.
for a in base/none base/adaptive sim_min16/adaptive sim_weight/adaptive; do
  for ((s = first; s < first + seeds; s++)); do
    [ -f "$confirm/$a/seed_$s/episodes.csv" ] || {
      echo "study_figure2_stepsize.sh: $confirm/$a/seed_$s/episodes.csv is missing; expected the confirmatory test's 80 complete runs (scripts/study_queue.sh restore)" >&2
      exit 2; }
  done
done
# The pin of study_figure2 and of the confirmatory test: their binary is copied when the
# confirmatory test's folder holds it, else the commit is built.
pin_binary "$out" paper_cartpole 62867a0c360ecda31e368af2648b7d6d75f9033f "$confirm"
paper_study_setup study_figure2_stepsize.sh "$out" "$seeds" CartPole-v0 200

for ((n = 10; n <= seeds; n += 10)); do
  study_run base "$n" fixed1 --first-seed "$first"
  study_run scale025 "$n" adaptive,fixed1 --first-seed "$first" --sim-update scale:x=0.25
done

link_arms "$out" base base scale025
ln -sfn "$(realpath "$confirm/base/none")" "$out/all/none"
ln -sfn "$(realpath "$confirm/base/adaptive")" "$out/all/adaptive"
ln -sfn "$(realpath "$confirm/sim_min16/adaptive")" "$out/all/adaptive@sim_min16"
ln -sfn "$(realpath "$confirm/sim_weight/adaptive")" "$out/all/adaptive@sim_weight"
window=$((episodes < 10 ? episodes : 10))
stats=(--report --threshold 195 --window "$window" --detect 5 --ceiling 200)
/usr/bin/python3 experiments/strategy_differences.py "$out/all" "${stats[@]}" --write "$out/all" \
  --pairs "adaptive@scale025:adaptive,fixed1@scale025:fixed1" > /dev/null
mkdir -p "$out/descriptive"
/usr/bin/python3 experiments/strategy_differences.py "$out/all" "${stats[@]}" --write "$out/descriptive" \
  --pairs "adaptive@scale025:adaptive@sim_min16,adaptive@scale025:adaptive@sim_weight" > /dev/null
echo "study_figure2_stepsize.sh: statistics in $out/all/statistics.md and $out/descriptive/statistics.md"
