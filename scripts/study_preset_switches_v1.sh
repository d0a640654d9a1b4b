#!/usr/bin/env bash
# Issue 15 follow-up: which of the paper preset's switches lowers fixed5 and adaptive on
# CartPole-v1? The CartPole-v1 study (scripts/study_cartpole_v1.sh, 40 seeds) found both arms
# lower under --preset paper than under --preset defaults (AUC -61.5 and -44.4, Holm over 5),
# and none not distinguishable between the presets. The preset changes three switches
# (docs/paper-preset.md; its fourth, --sim-update, is full under both). This turns each on alone.
# Written down before any of its runs (docs/results.md, "Which paper switch lowers fixed5 and
# adaptive on CartPole-v1"):
#   CartPole-v1, 100 episodes, --preset defaults and one switch at the paper's value, fixed5 and
#   adaptive, seeds 0-39 in blocks of 10 (every arm at the same seeds when a session stops), the
#   CartPole-v1 study's flags and pinned binary (cv1_study_setup). One folder per switch:
#     tq_off/     --terminal-aware-q off
#     term_none/  --rollout-termination none
#     refit0/     --refit-dynamics-every 0
#   test (<out>/all/vs_defaults/statistics.md, copied to <out>/statistics.md): each arm with one
#   switch against the same arm of the CartPole-v1 study under --preset defaults, seeds 0-39:
#   AUC, two-sided Welch, Holm over the 6 pairs;
#   secondary (<out>/all/vs_paper/statistics.md): each against the same arm under --preset
#   paper, Holm over its own 6 pairs (how much of the gap one switch leaves);
#   a diverged run is left out and listed in <out>/all/failed.txt.
#   scripts/study_preset_switches_v1.sh [out, default runs/study_preset_switches_v1] [CV1]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_preset_switches_v1}"
cv1="${2:-runs/study_cartpole_v1}"
seeds=40 arms=(fixed5 adaptive)
for p in defaults paper; do
  for a in "${arms[@]}"; do
    need_runs study_preset_switches_v1.sh "$cv1/$p/$a" 0 "$seeds" \
      "the CartPole-v1 study's complete runs of seeds 0-39 (scripts/study_queue.sh restore)"
  done
done
declare -A flag=([tq_off]="--terminal-aware-q off" [term_none]="--rollout-termination none"
                 [refit0]="--refit-dynamics-every 0")
switches=(tq_off term_none refit0)
# STUDY_EPISODES shortens every run, for a smoke test of this script only.
cv1_study_setup "$out" "$cv1" --preset defaults
for ((n = 10; n <= seeds; n += 10)); do
  # shellcheck disable=SC2086  # a switch's flag is two words
  for s in "${switches[@]}"; do study_run "$s" "$n" "$(IFS=,; echo "${arms[*]}")" ${flag[$s]}; done
done

failed=""
rm -rf "$out/all"
for p in defaults paper; do
  dir="$out/all/vs_$p" pairs=""
  for a in "${arms[@]}"; do
    need_runs --diverged study_preset_switches_v1.sh "$cv1/$p/$a" 0 "$seeds" "all $seeds runs finished before the statistics"
    link_seeds "$dir" "$a" "$cv1/$p/$a" 0 "$seeds"
    for s in "${switches[@]}"; do
      need_runs --diverged study_preset_switches_v1.sh "$out/$s/$a" 0 "$seeds" "all $seeds runs finished before the statistics"
      link_seeds "$dir" "$a@$s" "$out/$s/$a" 0 "$seeds"
      pairs+="$a@$s:$a,"
    done
  done
  /usr/bin/python3 experiments/strategy_differences.py "$dir" --report --threshold 475 \
    --window $((episodes < 10 ? episodes : 10)) --detect 25 --write "$dir" --pairs "${pairs%,}" > /dev/null
done
printf '%s' "$failed" > "$out/all/failed.txt"
# A copy outside all/ (which snapshots leave out) tells the queue on any machine that the test is
# finished.
cp "$out/all/vs_defaults/statistics.md" "$out/statistics.md.tmp"
mv "$out/statistics.md.tmp" "$out/statistics.md"
echo "study_preset_switches_v1.sh: statistics in $out/all/vs_defaults/statistics.md (copy in $out/statistics.md) and $out/all/vs_paper/statistics.md"
