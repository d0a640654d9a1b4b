#!/usr/bin/env bash
# The statistics of the CartPole-v1 study (scripts/study_cartpole_v1.sh) on its seeds 0 .. SEEDS-1,
# for the study's end (SEEDS 40) and for a look at the blocks done so far (an interim look is
# descriptive: the study runs to its planned seeds whatever a look shows). Into DEST:
#   <preset>/            the primary arms of each preset (none, fixed1, fixed5, adaptive, the
#                        matched random stop), pairs adaptive:none, fixed1:none, fixed5:none,
#                        rs:none, adaptive:rs, adaptive:fixed1, adaptive:fixed5 (Holm over the 7)
#   between_presets/     each primary arm under paper against itself under defaults (Holm over 5)
#   <preset>_extras/     with EXTRA_SEEDS > 0: fixed2, fixed3, fixed10 and adaptive-unnorm on
#                        seeds 0 .. EXTRA_SEEDS-1, each against none and the matched random stop
#                        of the same seeds (Holm over the 8 pairs)
#   <preset>_horizons/   with EXTRA_SEEDS > 0, exploratory (added on 2026-12-24 after the extras'
#                        reports were read): every arm but the random stop on seeds
#                        0 .. EXTRA_SEEDS-1 side by side, none and fixed1-10 and both adaptive
#                        rules, and the one pair adaptive-unnorm:adaptive (Holm over that 1)
# Each folder holds links to the runs it used (<arm>/seed_<k>), statistics.md,
# per_run_metrics.csv and the performance profiles. Every run a report needs must be complete or
# diverged (a FAILED file), else the script stops, naming it, before any report is written; a
# diverged run is left out of the reports (their run counts show it) and listed in DEST/failed.txt.
#   scripts/study_cartpole_v1_stats.sh OUT SEEDS DEST [EXTRA_SEEDS, default 0]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
source scripts/study_lib.sh
[ $# -ge 3 ] && [ $# -le 4 ] || { echo "study_cartpole_v1_stats.sh: expected OUT SEEDS DEST [EXTRA_SEEDS], got $# arguments" >&2; exit 2; }
out="$1" seeds="$2" dest="${3%/}" extra="${4:-0}"
[ -n "$dest" ] || { echo "study_cartpole_v1_stats.sh: DEST '$3' is empty or the root; expected a folder for the reports" >&2; exit 2; }
[[ "$seeds" =~ ^[1-9][0-9]*$ ]] || { echo "study_cartpole_v1_stats.sh: SEEDS '$seeds' is not a positive integer; expected e.g. 20" >&2; exit 2; }
[[ "$extra" =~ ^(0|[1-9][0-9]*)$ ]] || { echo "study_cartpole_v1_stats.sh: EXTRA_SEEDS '$extra' is not 0 or a positive integer; expected e.g. 20" >&2; exit 2; }
# The extras are compared with none and the random stop of their own seeds.
[ "$extra" -le "$seeds" ] || { echo "study_cartpole_v1_stats.sh: EXTRA_SEEDS $extra exceeds SEEDS $seeds; expected at most SEEDS (the extras' none and random stop come from the primary blocks)" >&2; exit 2; }
presets=(defaults paper)
extras=(fixed2 fixed3 fixed10 adaptive-unnorm)
declare -A rs
for p in "${presets[@]}"; do
  [ -s "$out/$p/matched_horizon.txt" ] || { echo "study_cartpole_v1_stats.sh: $out/$p/matched_horizon.txt is missing; expected the study's matched horizon" >&2; exit 2; }
  rs[$p]="random-stop:mean=$(cat "$out/$p/matched_horizon.txt")"
done

# need FOLDER N: FOLDER/seed_0 .. seed_<N-1> each complete or diverged; the diverged ones are
# added to `failed`.
failed=""
need() { need_runs --diverged study_cartpole_v1_stats.sh "$1" 0 "$2" "seeds 0-$(($2 - 1)) finished"; }
# link DIR NAME FOLDER N: DIR/NAME/seed_<k> -> FOLDER/seed_<k>, k < N, for the complete runs.
link() { link_seeds "$1" "$2" "$3" 0 "$4"; }
primary() { echo none fixed1 fixed5 adaptive "${rs[$1]}"; }

for p in "${presets[@]}"; do
  for a in $(primary "$p"); do need "$out/$p/$a" "$seeds"; done
  if [ "$extra" -gt 0 ]; then
    for a in "${extras[@]}"; do need "$out/${p}_extras/$a" "$extra"; done
    for a in none "${rs[$p]}"; do need "$out/$p/$a" "$extra"; done
  fi
done

# The window of episodes to threshold: 10, or the run length if shorter (a smoke test's runs).
episodes=$(( $(wc -l < "$out/defaults/none/seed_0/episodes.csv") - 1 ))
rm -rf "$dest.tmp"
mkdir -p "$dest.tmp"
printf '%s' "$failed" > "$dest.tmp/failed.txt"
[ -z "$failed" ] || printf 'study_cartpole_v1_stats.sh: diverged, left out of the reports:\n%s' "$failed" >&2
for p in "${presets[@]}"; do
  for a in $(primary "$p"); do link "$dest.tmp/$p" "$a" "$out/$p/$a" "$seeds"; done
  r="${rs[$p]}"
  cv1_report "$dest.tmp/$p" "adaptive:none,fixed1:none,fixed5:none,$r:none,adaptive:$r,adaptive:fixed1,adaptive:fixed5"
done
pairs=""
for p in "${presets[@]}"; do
  for a in none fixed1 fixed5 adaptive; do link "$dest.tmp/between_presets" "$a@$p" "$out/$p/$a" "$seeds"; done
  link "$dest.tmp/between_presets" "${rs[$p]}@$p" "$out/$p/${rs[$p]}" "$seeds"
done
for a in none fixed1 fixed5 adaptive; do pairs+="$a@paper:$a@defaults,"; done
cv1_report "$dest.tmp/between_presets" "$pairs${rs[paper]}@paper:${rs[defaults]}@defaults"
if [ "$extra" -gt 0 ]; then
  for p in "${presets[@]}"; do
    d="$dest.tmp/${p}_extras" r="${rs[$p]}" pairs=""
    for a in none "$r"; do link "$d" "$a" "$out/$p/$a" "$extra"; done
    for a in "${extras[@]}"; do link "$d" "$a" "$out/${p}_extras/$a" "$extra"; pairs+="$a:none,$a:$r,"; done
    cv1_report "$d" "${pairs%,}"
    d="$dest.tmp/${p}_horizons"
    for a in none fixed1 fixed5 adaptive; do link "$d" "$a" "$out/$p/$a" "$extra"; done
    for a in "${extras[@]}"; do link "$d" "$a" "$out/${p}_extras/$a" "$extra"; done
    cv1_report "$d" adaptive-unnorm:adaptive
  done
fi
# The reports replace an earlier DEST only once all are written.
rm -rf "$dest"
mv "$dest.tmp" "$dest"
echo "study_cartpole_v1_stats.sh: statistics in $dest/*/statistics.md"
