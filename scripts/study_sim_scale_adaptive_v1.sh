#!/usr/bin/env bash
# Issue 15 follow-up: does lowering the weight of the simulated gradients repair adaptive on
# CartPole-v1, as it repaired fixed1? The sim-scale test (scripts/study_sim_scale_v1.sh, 30
# seeds) found fixed1 --sim-update scale:x=0.25 above fixed1; for adaptive, whose loss the
# CartPole-v1 study measured at 40 seeds (below none by 106 AUC), that is the top map's open
# hypothesis. Written down before any of its runs (docs/results.md, "Adaptive with a lowered
# simulated weight on CartPole-v1"):
#   CartPole-v1, 100 episodes, --preset defaults --sim-update scale:x=0.25, adaptive, seeds 0-39
#   in blocks of 10, the CartPole-v1 study's flags and pinned binary (cv1_study_setup);
#   test: none and plain adaptive are the CartPole-v1 study's runs of the same seeds; AUC,
#   two-sided Welch, pairs adaptive@scale25:adaptive and adaptive@scale25:none, Holm over the 2
#   (<out>/all/seeds_0_39/statistics.md, copied to <out>/statistics.md); secondary, deciding nothing: the
#   same pairs on seeds 10-39 alone (<out>/all/seeds_10_39/, copy <out>/statistics_10_39.md), because
#   plain adaptive's seeds 0-9 are the mechanism study's runs (the same runs: same seeds, flags
#   and floats), whose contrast with `--sim-update weight` suggested this line of tests;
#   a diverged run is left out and listed in <out>/all/failed.txt.
#   scripts/study_sim_scale_adaptive_v1.sh [out, default runs/study_sim_scale_adaptive_v1] [CV1]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_sim_scale_adaptive_v1}"
cv1="${2:-runs/study_cartpole_v1}"
seeds=40
for a in none adaptive; do
  need_runs study_sim_scale_adaptive_v1.sh "$cv1/defaults/$a" 0 "$seeds" \
    "the CartPole-v1 study's complete runs of seeds 0-39 (scripts/study_queue.sh restore)"
done
# STUDY_EPISODES shortens every run, for a smoke test of this script only.
cv1_study_setup "$out" "$cv1" --preset defaults --sim-update scale:x=0.25
for ((n = 10; n <= seeds; n += 10)); do study_run scale25 "$n" adaptive; done

failed=""
rm -rf "$out/all"
# report DIR FIRST N: the test's pairs on seeds FIRST .. FIRST+N-1 of the three arms, into DIR.
report() {
  link_report study_sim_scale_adaptive_v1.sh "$1" "$2" "$3" "adaptive@scale25:adaptive,adaptive@scale25:none" \
    none "$cv1/defaults/none" adaptive "$cv1/defaults/adaptive" adaptive@scale25 "$out/scale25/adaptive"
}
report "$out/all/seeds_0_39" 0 "$seeds"
printf '%s' "$failed" > "$out/all/failed.txt"
report "$out/all/seeds_10_39" 10 30
# Copies outside all/; the last tells the queue on any machine that the test is finished.
keep_copies "$out" statistics_10_39.md=all/seeds_10_39/statistics.md statistics.md=all/seeds_0_39/statistics.md
echo "study_sim_scale_adaptive_v1.sh: statistics in $out/statistics.md (the test) and $out/statistics_10_39.md (seeds 10-39)"
