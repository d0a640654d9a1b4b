#!/usr/bin/env bash
# Issue 15 follow-up: which of the paper preset's switches lowers fixed5 and adaptive on
# CartPole-v1? The CartPole-v1 study (scripts/study_cartpole_v1.sh, 40 seeds) found both arms
# lower under --preset paper than under --preset defaults (AUC -61.5 and -44.4, Holm over 5),
# and none not distinguishable between the presets. The preset changes three flags
# (docs/paper-preset.md; the fourth, --sim-update, is full under both), and two are nested:
# --rollout-termination none also removes the terminal term of V-learning's Q (the Q tests
# imagined states with the same function), so term_none = tq_off + rollouts that never end, and
# the paper preset = term_none + refit0. Written down before any of its runs (docs/results.md,
# "Which paper switch lowers fixed5 and adaptive on CartPole-v1"):
#   CartPole-v1, 100 episodes, --preset defaults and one flag at the paper's value, the
#   CartPole-v1 study's flags and pinned binary (cv1_study_setup). One folder per flag:
#     tq_off/     --terminal-aware-q off         none, fixed5, adaptive
#     term_none/  --rollout-termination none     fixed5, adaptive
#     refit0/     --refit-dynamics-every 0       none, fixed5, adaptive
#   seeds 0-39 in blocks of 10, every folder's block before the next block (a stop leaves every
#   arm at the same seeds);
#   stage 0, a check of the nesting: none with --rollout-termination none, seeds 0-1
#   (check_term_none/), must equal none of tq_off/ (experiments/compare_runs.py; none makes no
#   rollout, so only the Q could differ); the script stops on any difference; whether those runs
#   differ from the defaults' none (the check is vacuous if not) is recorded beside it
#   (<out>/nesting_checked.txt);
#   test (<out>/all/vs_defaults/statistics.md, copied to <out>/statistics.md): for fixed5 and
#   adaptive, each flag against the same arm under --preset defaults (the study's runs of seeds
#   0-39), and term_none against tq_off (rollout termination alone, the Q's term off in both):
#   AUC, two-sided Welch, Holm over the 8 pairs;
#   secondary, deciding nothing: each fixed5 and adaptive arm against the same arm under --preset
#   paper (<out>/all/vs_paper/, Holm over its 6 pairs; copy <out>/statistics_vs_paper.md); none's
#   two arms against none under --preset defaults (<out>/all/none/, Holm over 2; copy
#   <out>/statistics_none.md); each fixed5 and adaptive arm's mean horizon over seeds 0-39
#   (experiments/matched_horizon.py; <out>/horizons.md);
#   a diverged run is left out and listed in <out>/all/failed.txt.
#   scripts/study_preset_switches_v1.sh [out, default runs/study_preset_switches_v1] [CV1]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
out="${1:-runs/study_preset_switches_v1}"
cv1="${2:-runs/study_cartpole_v1}"
seeds=40
for f in defaults/none defaults/fixed5 defaults/adaptive paper/fixed5 paper/adaptive; do
  need_runs study_preset_switches_v1.sh "$cv1/$f" 0 "$seeds" \
    "the CartPole-v1 study's complete runs of seeds 0-39 (scripts/study_queue.sh restore)"
done
declare -A flag=([tq_off]="--terminal-aware-q off" [term_none]="--rollout-termination none"
                 [refit0]="--refit-dynamics-every 0")
declare -A arms=([tq_off]=none,fixed5,adaptive [term_none]=fixed5,adaptive [refit0]=none,fixed5,adaptive)
switches=(tq_off term_none refit0)
# STUDY_EPISODES shortens every run, for a smoke test of this script only.
cv1_study_setup "$out" "$cv1" --preset defaults

# shellcheck disable=SC2086  # a flag is two words
if [ ! -f "$out/nesting_checked.txt" ]; then
  study_run check_term_none 2 none ${flag[term_none]}
  study_run tq_off 2 none ${flag[tq_off]}
  /usr/bin/python3 experiments/compare_runs.py "$out/check_term_none" "$out/tq_off" > "$out/nesting_check.txt" 2>&1 || {
    cat "$out/nesting_check.txt" >&2
    echo "study_preset_switches_v1.sh: none with --rollout-termination none differs from none with --terminal-aware-q off on seeds 0-1; expected the same runs (the nesting this design reads its pairs by)" >&2
    exit 2; }
  # The check says something only if the Q's terminal term changes these runs at all: recorded
  # beside it (both seeds equal to the defaults' none would make it vacuous; not a stop).
  rc=0
  /usr/bin/python3 experiments/compare_runs.py "$out/check_term_none" "$cv1/defaults" >> "$out/nesting_check.txt" 2>&1 || rc=$?
  [ "$rc" -le 1 ] || { cat "$out/nesting_check.txt" >&2; exit 2; }
  [ "$rc" -eq 1 ] || echo "study_preset_switches_v1.sh: none with --rollout-termination none equals the defaults' none on seeds 0-1: the nesting check above is vacuous" >> "$out/nesting_check.txt"
  mv "$out/nesting_check.txt" "$out/nesting_checked.txt"
fi
for ((n = 10; n <= seeds; n += 10)); do
  # shellcheck disable=SC2086
  for s in "${switches[@]}"; do study_run "$s" "$n" "${arms[$s]}" ${flag[$s]}; done
done

failed=""
rm -rf "$out/all"
# report DIR PAIRS ARM FOLDER...: seeds 0-39 of each FOLDER as ARM, PAIRS' report into all/DIR.
report() {
  local dir="$out/all/$1" pairs="$2"
  shift 2
  link_report study_preset_switches_v1.sh "$dir" 0 "$seeds" "$pairs" "$@"
}
specs=() pairs=""
for a in fixed5 adaptive; do
  specs+=("$a" "$cv1/defaults/$a")
  for s in "${switches[@]}"; do specs+=("$a@$s" "$out/$s/$a"); pairs+="$a@$s:$a,"; done
  pairs+="$a@term_none:$a@tq_off,"
done
report vs_defaults "${pairs%,}" "${specs[@]}"
specs=() pairs=""
for a in fixed5 adaptive; do
  specs+=("$a@paper" "$cv1/paper/$a")
  for s in "${switches[@]}"; do specs+=("$a@$s" "$out/$s/$a"); pairs+="$a@$s:$a@paper,"; done
done
report vs_paper "${pairs%,}" "${specs[@]}"
report none "none@tq_off:none,none@refit0:none" none "$cv1/defaults/none" none@tq_off "$out/tq_off/none" \
  none@refit0 "$out/refit0/none"
printf '%s' "$failed" > "$out/all/failed.txt"

# Descriptive: each arm's mean horizon (simulated transitions kept per start state).
: > "$out/horizons_log.txt"
{
  echo "# Mean horizon over seeds 0-39 (experiments/matched_horizon.py <arm> 40 20; diverged runs left out)"
  echo
  echo "| arm | defaults | tq_off | term_none | refit0 | paper |"
  echo "|---|---|---|---|---|---|"
  for a in fixed5 adaptive; do
    row="| $a |"
    for f in "$cv1/defaults/$a" "$out/tq_off/$a" "$out/term_none/$a" "$out/refit0/$a" "$cv1/paper/$a"; do
      # A table that describes must not stop the study: a failure is written as n/a, its reason
      # kept in horizons_log.txt (with the seeds each value came from).
      row+=" $(/usr/bin/python3 experiments/matched_horizon.py "$f" "$seeds" 20 2>> "$out/horizons_log.txt" || echo n/a) |"
    done
    echo "$row"
  done
} > "$out/horizons.md.tmp"
mv "$out/horizons.md.tmp" "$out/horizons.md"
# Copies outside all/; the last tells the queue on any machine that the test is finished.
keep_copies "$out" statistics_vs_paper.md=all/vs_paper/statistics.md statistics_none.md=all/none/statistics.md \
  statistics.md=all/vs_defaults/statistics.md
echo "study_preset_switches_v1.sh: statistics in $out/statistics.md (the test), $out/statistics_vs_paper.md, $out/statistics_none.md and $out/horizons.md"
