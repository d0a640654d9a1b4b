#!/usr/bin/env bash
# Issue 15 part 4b, confirmatory test on fresh seeds. The 20-seed Figure 2 ablations
# (scripts/study_figure2.sh, seeds 0-19) left the pre-set tests on the last 20% just short of
# Holm significance, and a count chosen after seeing them (runs whose last 20% is at the 200
# ceiling) separated the arms strongly. A count chosen after the data is not evidence, so this
# script tests it, written down before any of its runs (docs/results.md, "Confirmatory test"):
#   seeds 20-39 (new), CartPole-v0, 200 episodes, the same pinned binary as study_figure2
#   (62867a0, AVX2 cap), arms none, adaptive, adaptive --sim-update min:n=16, adaptive
#   --sim-update weight;
#   primary: runs whose last 20% is at 200, pairs adaptive@sim_min16:adaptive,
#   adaptive@sim_weight:adaptive, none:adaptive, two-sided Fisher exact, Holm over the 3 pairs
#   (strategy_differences.py --ceiling 200); prediction: each first arm has more;
#   secondary: Welch on the last 20% and on AUC, the same 3 pairs, Holm over them.
# Seeds run in blocks of 10 for every arm (a stop leaves the arms at the same seeds); the
# statistics are written only when all runs are complete: <out>/all/statistics.md.
#   scripts/study_figure2_confirm.sh [out, default runs/study_figure2_confirm] [SEEDS, default 20]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_figure2_confirm}"
first=20
# The pin of study_figure2: its binary is copied when that study's folder holds it, else the
# commit is built.
pin_binary "$out" paper_cartpole 62867a0c360ecda31e368af2648b7d6d75f9033f runs/study_figure2
paper_study_setup study_figure2_confirm.sh "$out" "${2:-20}" CartPole-v0 200

for ((n = 10; n < seeds + 10; n += 10)); do
  (( n > seeds )) && n=$seeds
  study_run base "$n" none,adaptive --first-seed "$first"
  study_run sim_min16 "$n" adaptive --first-seed "$first" --sim-update min:n=16
  study_run sim_weight "$n" adaptive --first-seed "$first" --sim-update weight
done

link_arms "$out" base base sim_min16 sim_weight
window=$((episodes < 10 ? episodes : 10))
/usr/bin/python3 experiments/strategy_differences.py "$out/all" --report --threshold 195 --window "$window" --detect 5 \
  --ceiling 200 --write "$out/all" \
  --pairs "adaptive@sim_min16:adaptive,adaptive@sim_weight:adaptive,none:adaptive" > /dev/null
echo "study_figure2_confirm.sh: statistics in $out/all/statistics.md"
