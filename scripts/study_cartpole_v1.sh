#!/usr/bin/env bash
# Issue 15 part 4a: V-learning on CartPole-v1 (500-step limit), 100 episodes per run,
# `--preset defaults` (this framework's agent) against `--preset paper` (the paper's reading,
# docs/paper-preset.md). Primary arms: none, fixed1, fixed5, adaptive, and random-stop with its
# mean horizon matched to adaptive's; extras at fewer seeds: fixed2, fixed3, fixed10,
# adaptive-unnorm. AUC (mean return over all 100 episodes) is the primary metric.
#
# Stages, each resumable (rerun the script after a kill: complete runs are kept, a run killed
# mid-way resumes from its checkpoint, written every 10 episodes):
#   1. adaptive, seeds 0-9, each preset; the matched mean horizon m of each preset, written once
#      to <out>/<preset>/matched_horizon.txt: adaptive's simulated transitions kept per start
#      state, averaged over the learning steps of those 10 runs (each episode's mean weighted by
#      its length), rounded to 2 decimals; a diverged seed is left out (matched_horizon_source.txt
#      says which seeds were used). Later seeds use the same m.
#   2. the primary arms in blocks of 10 seeds (0-9 of both presets, then 10-19, ...) up to SEEDS,
#      so that a stop leaves both presets at the same seeds;
#      After the first block: the other rules of docs/rollout-rules.md (mbpo, macura, m2ac,
#      infoprop, steve) at their documented defaults, seeds 0-9, --preset defaults (issue 15
#      part 4d, the CartPole-v1 column of the rule laboratory);
#   3. the extras, into <out>/<preset>_extras, in blocks of 10 up to EXTRA_SEEDS;
#   4. <out>/report: the corrected statistics (scripts/study_cartpole_v1_stats.sh, which runs
#      experiments/strategy_differences.py --report) of each preset, between presets and of the
#      extras; <out>/rules: the rule laboratory's arms at seeds 0-9, each against none and
#      random-stop.
# Each invocation appends its wall seconds to <out>/invocations.txt. The binary is built and
# copied to <out>/.bin on the first invocation and used by every later one (its commit in
# <out>/.bin/commit): remove <out>/.bin only together with the runs it made.
# EXTRA_SEEDS 0 skips stage 3 (e.g. `... 10 0` finishes the first block and the rule laboratory,
# then writes the statistics).
#   scripts/study_cartpole_v1.sh [out, default runs/study_cartpole_v1] [SEEDS, default 40] [EXTRA_SEEDS, default 20]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/study_cartpole_v1}"
seeds="${2:-40}"
extra_seeds="${3:-20}"
[[ "$seeds" =~ ^[1-9][0-9]*$ && $((seeds % 10)) -eq 0 ]] || {
  echo "study_cartpole_v1.sh: SEEDS '$seeds' is not a positive multiple of 10; expected e.g. 40 (blocks of 10 seeds)" >&2
  exit 2
}
[[ "$extra_seeds" =~ ^(0|[1-9][0-9]*)$ && $((extra_seeds % 10)) -eq 0 ]] || {
  echo "study_cartpole_v1.sh: EXTRA_SEEDS '$extra_seeds' is not 0 or a positive multiple of 10; expected e.g. 20 (blocks of 10 seeds; 0 skips the extras)" >&2
  exit 2
}
(( extra_seeds <= seeds )) || {
  echo "study_cartpole_v1.sh: EXTRA_SEEDS $extra_seeds exceeds SEEDS $seeds; expected at most SEEDS (the extras are compared with the primary arms' none and random stop of the same seeds)" >&2
  exit 2
}
source scripts/study_lib.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
pin_binary "$out" paper_cartpole
bin="$out/.bin/paper_cartpole"
# STUDY_EPISODES shortens every run, for a smoke test of this script only.
episodes="${STUDY_EPISODES:-100}"
common=(--env CartPole-v1 --episodes "$episodes" --jobs 2 --checkpoint-every 10 --log-level warn
        --plot-script "$root/experiments/plot_paper_cartpole.gp")
presets=(defaults paper)

run() {  # preset, folder, seeds, strategies
  logged_run "$out" "$2 --seeds $3 --strategies $4" "$bin" "${common[@]}" --preset "$1" --seeds "$3" --strategies "$4" --out "$2"
}

for p in "${presets[@]}"; do run "$p" "$out/$p" 10 adaptive; done
declare -A rs
for p in "${presets[@]}"; do
  matched_horizon "$out/$p" 10 20
  rs[$p]="random-stop:mean=$matched"
done
declare -A primary
for p in "${presets[@]}"; do primary[$p]="none,fixed1,fixed5,adaptive,${rs[$p]}"; done
# The other rules of docs/rollout-rules.md, each at its documented defaults (issue 15 part 4d,
# the CartPole-v1 column of the rule laboratory), 10 seeds under --preset defaults, into the same
# folder, so that they are compared with the primary arms' runs of the same seeds and binary.
rules="mbpo,macura,m2ac,infoprop,steve"
for ((n = 10; n <= seeds; n += 10)); do
  for p in "${presets[@]}"; do run "$p" "$out/$p" "$n" "${primary[$p]}"; done
  if [ "$n" -eq 10 ]; then run defaults "$out/defaults" 10 "$rules"; fi
done
for ((n = 10; n <= extra_seeds; n += 10)); do
  for p in "${presets[@]}"; do run "$p" "$out/${p}_extras" "$n" fixed2,fixed3,fixed10,adaptive-unnorm; done
done

# Statistics (scripts/study_cartpole_v1_stats.sh, into <out>/report): per preset, the primary
# arms against none and random-stop (Holm over the pairs of each metric); between presets, each
# primary arm under paper against itself under defaults; per preset, the extras against none and
# random-stop on their seeds (and, exploratory, every arm of the extras' seeds side by side).
bash scripts/study_cartpole_v1_stats.sh "$out" "$seeds" "$out/report" "$extra_seeds"
# The rule laboratory's CartPole column: every rule against none and against random-stop (Holm
# over the 16 pairs of each metric), on the seeds all of them have (0-9), in <out>/rules.
r="${rs[defaults]}"
mkdir -p "$out/rules"
pairs=""
for s in none fixed1 fixed5 adaptive "$r" ${rules//,/ }; do
  [ -d "$out/defaults/$s" ] || continue
  mkdir -p "$out/rules/$s"
  for k in $(seq 0 9); do
    if [ -d "$out/defaults/$s/seed_$k" ]; then ln -sfn "$(realpath "$out/defaults/$s/seed_$k")" "$out/rules/$s/seed_$k"; fi
  done
  [ "$s" = none ] || pairs+="$s:none,"
  [ "$s" = none ] || [ "$s" = "$r" ] || pairs+="$s:$r,"
done
cv1_report "$out/rules" "${pairs%,}"
echo "study_cartpole_v1.sh: statistics in $out/report/*/statistics.md and $out/rules/statistics.md"
