#!/usr/bin/env bash
# Issue 15 follow-up: does adaptive help on CartPole-v1 once its simulated V update is repaired?
# The CartPole-v1 study (scripts/study_cartpole_v1.sh) found adaptive below none, the matched
# random stop and fixed5 at 40 seeds; the mechanism study found `--sim-update weight` (the
# simulated loss x picked / N_rollout) above plain adaptive at 10 seeds, and not distinguishable
# from none (-26.9 ± 75.6 AUC). This test asks, at the study's 40 seeds, whether the repaired
# adaptive beats none and whether its uncertainty stop beats a random stop given the same update
# and the same mean horizon. Written down before any of its runs (docs/results.md, "Repaired
# adaptive at 40 seeds"):
#   CartPole-v1, 100 episodes, --preset defaults, seeds 0-39, the CartPole-v1 study's pinned
#   binary (aff488a, AVX2 cap; copied from CV1, default runs/study_cartpole_v1), its flags;
#   new arms, both with --sim-update weight: adaptive, and random-stop:mean=m with m matched to
#   that adaptive arm's seeds 0-9 (experiments/matched_horizon.py, once, <out>/sim_weight/
#   matched_horizon.txt);
#   none and plain adaptive are the CartPole-v1 study's runs of the same seeds (all 40 of each
#   must be complete);
#   primary: AUC, pairs adaptive@sim_weight:none, adaptive@sim_weight:<rs>@sim_weight,
#   adaptive@sim_weight:adaptive, <rs>@sim_weight:none, Welch, Holm over the 4
#   (<out>/all/statistics.md); the last 20% and the threshold count are secondary.
# Seeds run in blocks of 10 for both arms; the statistics are written only when all runs are
# complete (a diverged run stops them, naming it).
#   scripts/study_sim_weight_v1.sh [out, default runs/study_sim_weight_v1] [CV1, default runs/study_cartpole_v1]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_sim_weight_v1}"
cv1="${2:-runs/study_cartpole_v1}"
seeds=40
for a in none adaptive; do
  need_runs study_sim_weight_v1.sh "$cv1/defaults/$a" 0 "$seeds" \
    "the CartPole-v1 study's complete runs of seeds 0-39 (scripts/study_queue.sh restore)"
done
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
pin_binary "$out" paper_cartpole aff488a194d7983a3e0be36e8b16ddf436370359 "$cv1"
bin="$out/.bin/paper_cartpole"
# STUDY_EPISODES shortens every run, for a smoke test of this script only.
episodes="${STUDY_EPISODES:-100}"
common=(--env CartPole-v1 --episodes "$episodes" --jobs 2 --checkpoint-every 10 --log-level warn
        --plot-script "$root/experiments/plot_paper_cartpole.gp" --preset defaults --sim-update weight)
run() {  # seeds, strategies
  logged_run "$out" "sim_weight --seeds $1 --strategies $2" "$bin" "${common[@]}" --seeds "$1" --strategies "$2" --out "$out/sim_weight"
}
run 10 adaptive
matched_horizon "$out/sim_weight" 10 20
rs="random-stop:mean=$matched"
for ((n = 10; n <= seeds; n += 10)); do run "$n" "adaptive,$rs"; done

for a in adaptive "$rs"; do
  need_runs study_sim_weight_v1.sh "$out/sim_weight/$a" 0 "$seeds" "all $seeds runs complete before the statistics"
done
link_arms "$out" base sim_weight
for a in none adaptive; do ln -sfn "$(realpath "$cv1/defaults/$a")" "$out/all/$a"; done
/usr/bin/python3 experiments/strategy_differences.py "$out/all" --report --threshold 475 \
  --window $((episodes < 10 ? episodes : 10)) --detect 25 --write "$out/all" \
  --pairs "adaptive@sim_weight:none,adaptive@sim_weight:$rs@sim_weight,adaptive@sim_weight:adaptive,$rs@sim_weight:none" > /dev/null
echo "study_sim_weight_v1.sh: statistics in $out/all/statistics.md"
