#!/usr/bin/env bash
# Before a study's pinned binary (OUT/.bin/paper_cartpole) is replaced by a faster build of
# later code: does the new binary reproduce the study's runs? Reruns seed 0 of every arm of
# scripts/study_cartpole_v1.sh's folders (OUT/defaults, OUT/paper, OUT/<preset>_extras) with
# BIN, the study's flags and the study's kernel settings (AR_KERNEL_ISA and OPENBLAS_CORETYPE,
# from scripts/study_lib.sh), for EPISODES episodes, and compares them with the study's runs over the
# episodes both have (experiments/compare_runs.py --prefix). Exit 0 only when every arm's
# seed 0 is identical; the reruns go to a temporary folder that is removed.
#   scripts/study_repin_check.sh OUT BIN [EPISODES, default 30]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:?usage: study_repin_check.sh OUT BIN [EPISODES]}"
bin="${2:?usage: study_repin_check.sh OUT BIN [EPISODES]}"
episodes="${3:-30}"
[ -d "$out" ] || { echo "study_repin_check.sh: OUT '$out' is not a folder; expected a study folder such as runs/study_cartpole_v1" >&2; exit 2; }
[ -x "$bin" ] || { echo "study_repin_check.sh: BIN '$bin' is not an executable; expected a paper_cartpole binary" >&2; exit 2; }
[[ "$episodes" =~ ^[1-9][0-9]*$ ]] || { echo "study_repin_check.sh: EPISODES '$episodes' is not a positive integer; expected e.g. 30" >&2; exit 2; }
source "$root/scripts/study_lib.sh"
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
rc=0 checked=0
for dir in "$out"/defaults "$out"/paper "$out"/defaults_extras "$out"/paper_extras; do
  [ -f "$dir/config.txt" ] || continue
  name="$(basename "$dir")"
  preset="${name%_extras}"
  env="$(awk '$1 == "env" {print $2}' "$dir/config.txt")"
  arms=""
  for a in "$dir"/*/; do
    [ -f "$a/seed_0/episodes.csv" ] && arms="${arms:+$arms,}$(basename "$a")"
  done
  [ -n "$arms" ] || continue
  echo "$name: $arms ($env, preset $preset, $episodes episodes, AR_KERNEL_ISA=$AR_KERNEL_ISA, OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-unset})"
  "$bin" --env "$env" --preset "$preset" --episodes "$episodes" --seeds 1 --strategies "$arms" --jobs 2 \
    --no-plots --log-level warn --out "$tmp/$name" > /dev/null
  /usr/bin/python3 "$root/experiments/compare_runs.py" "$tmp/$name" "$dir" --prefix || rc=1
  checked=$((checked + 1))
done
[ "$checked" -gt 0 ] || { echo "study_repin_check.sh: no arm with a seed 0 run under '$out'; expected a study_cartpole_v1 folder" >&2; exit 2; }
exit "$rc"
