#!/usr/bin/env bash
# Issue 15 follow-up: does adaptive help on CartPole-v1 once its simulated V update is repaired?
# The CartPole-v1 study (scripts/study_cartpole_v1.sh) found adaptive below none, the matched
# random stop and fixed5 at 40 seeds; the mechanism study found `--sim-update weight` (the
# simulated loss x picked / N_rollout) above plain adaptive on seeds 0-9, and not distinguishable
# from none (-26.9 ± 75.6 AUC). This test asks, on seeds those runs did not use, whether the
# repaired adaptive beats none and whether its uncertainty stop beats a random stop given the
# same update and the same mean horizon. Written down before any of its runs (docs/results.md,
# "Repaired adaptive on CartPole-v1"):
#   CartPole-v1, 100 episodes, --preset defaults --sim-update weight, the CartPole-v1 study's
#   flags and pinned binary (aff488a, AVX2 cap; copied from CV1, default runs/study_cartpole_v1);
#   stage 1: the repaired adaptive on seeds 0-9, the mechanism study's seeds: they must equal its
#   runs (experiments/compare_runs.py against MECH/sim_weight/adaptive, default
#   runs/study_mechanism_v1, when that folder is there; the probe diagnostics that study recorded
#   are not compared) and give the matched mean horizon m =
#   1.04 written down (experiments/matched_horizon.py, as in the study; another m stops here);
#   stage 2: seeds 10-39 of the repaired adaptive and of random-stop:mean=1.04 with the same
#   update, in blocks of 10;
#   test, on seeds 10-39 only (30 per arm): none and plain adaptive are the CartPole-v1 study's
#   runs of those seeds; AUC, two-sided Welch, pairs adaptive@sim_weight:none,
#   adaptive@sim_weight:<rs>@sim_weight, adaptive@sim_weight:adaptive, <rs>@sim_weight:none,
#   Holm over the 4 (<out>/all/statistics.md, copied to <out>/statistics.md); a diverged run is left out and listed in
#   <out>/all/failed.txt.
#   scripts/study_sim_weight_v1.sh [out, default runs/study_sim_weight_v1] [CV1] [MECH]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_sim_weight_v1}"
cv1="${2:-runs/study_cartpole_v1}"
mech="${3:-runs/study_mechanism_v1}"
first=10 seeds=30
for a in none adaptive; do
  need_runs study_sim_weight_v1.sh "$cv1/defaults/$a" "$first" "$seeds" \
    "the CartPole-v1 study's complete runs of seeds 10-39 (scripts/study_queue.sh restore)"
done
# STUDY_EPISODES shortens every run, for a smoke test of this script only.
cv1_study_setup "$out" "$cv1" --preset defaults --sim-update weight
run() { study_run sim_weight "$@"; }  # seeds, strategies, flags...
run 10 adaptive
if [ -z "${STUDY_EPISODES:-}" ] && [ -d "$mech/sim_weight/adaptive" ] && [ ! -f "$out/stage1_reproduced.txt" ]; then
  # The same seeds, flags and arithmetic as the mechanism study's weight arm (its diagnostics do
  # not change a run): the new binary must reproduce them on this update's code path.
  mkdir -p "$out/stage1_check/mech" "$out/stage1_check/new"
  ln -sfn "$(realpath "$mech/sim_weight/adaptive")" "$out/stage1_check/mech/adaptive"
  ln -sfn "$(realpath "$out/sim_weight/adaptive")" "$out/stage1_check/new/adaptive"
  # Its probe diagnostics (policy change, novelty) were recorded there and not here.
  /usr/bin/python3 experiments/compare_runs.py "$out/stage1_check/mech" "$out/stage1_check/new" \
    --ignore policy_change,mean_novelty,mean_real_novelty > "$out/stage1_check.txt" 2>&1 || {
    cat "$out/stage1_check.txt" >&2
    echo "study_sim_weight_v1.sh: seeds 0-9 differ from $mech/sim_weight/adaptive; expected the same runs (the pin does not compute as the mechanism study did)" >&2
    exit 2; }
  mv "$out/stage1_check.txt" "$out/stage1_reproduced.txt"
fi
matched_horizon "$out/sim_weight" 10 20
[ -n "${STUDY_EPISODES:-}" ] || [ "$matched" = 1.04 ] || {
  echo "study_sim_weight_v1.sh: matched mean $matched; expected 1.04, the value the test was written down with" >&2
  exit 2; }
rs="random-stop:mean=$matched"
for ((n = 10; n <= seeds; n += 10)); do run "$n" "adaptive,$rs" --first-seed "$first"; done

# The test's seeds only: links to seeds 10-39 of each arm; a diverged run is left out and listed.
failed=""
rm -rf "$out/all"
link_report study_sim_weight_v1.sh "$out/all" "$first" "$seeds" \
  "adaptive@sim_weight:none,adaptive@sim_weight:$rs@sim_weight,adaptive@sim_weight:adaptive,$rs@sim_weight:none" \
  none "$cv1/defaults/none" adaptive "$cv1/defaults/adaptive" adaptive@sim_weight "$out/sim_weight/adaptive" \
  "$rs@sim_weight" "$out/sim_weight/$rs"
printf '%s' "$failed" > "$out/all/failed.txt"
# A copy outside all/ tells the queue on any machine that the test is finished.
keep_copies "$out" statistics.md=all/statistics.md
echo "study_sim_weight_v1.sh: statistics in $out/all/statistics.md (copy in $out/statistics.md)"
