#!/usr/bin/env bash
# scripts/study_lib.sh.
# pin_binary OUT NAME COMMIT FROM: a study pinned to a given commit records its full hash and
# copies the binary of another study pinned to the same commit; a folder pinned to another commit,
# or a COMMIT that is not one, is refused with both named and nothing written; a FROM pinned to
# another commit is not copied from (the commit is built instead).
# need_runs: complete runs pass; a missing or unfinished one stops with exit 2 naming it; with
# --diverged a FAILED run passes and is listed once in `failed`.
# matched_value: the tool runs once, its value and source kept; a failure leaves neither file.
# cv1_study_setup + study_run: the CartPole-v1 study's pinned binary is copied from its folder,
# and a run gets the study's flags, then the setup's, then the run's, one thread, and is logged by
# its label.
# link_report: a name holding '=' keeps it; complete runs linked, a diverged one left out and listed
# in `failed`; the report gets the study's metrics and the pairs.
# keep_copies: each copy made, in the order given, no temporary left; a missing source stops
# before the copies after it.
set -euo pipefail
lib="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

git -C "$work" init -q repo
cd "$work/repo"
git -c user.name=t -c user.email=t@t commit -q --allow-empty -m one
c1="$(git rev-parse HEAD)"
git -c user.name=t -c user.email=t@t commit -q --allow-empty -m two
c2="$(git rev-parse HEAD)"

pin() { ( source "$lib"; pin_binary "$@" ) 2>&1; }

mkdir -p from/.bin
echo "$c1" > from/.bin/commit
printf 'binary of c1' > from/.bin/tool; chmod +x from/.bin/tool

# Pinned by a short hash: the full hash is recorded and FROM's binary copied.
pin a tool "${c1:0:7}" from > /dev/null || fail "pinning a to c1 failed"
[ "$(cat a/.bin/commit)" = "$c1" ] || fail "a/.bin/commit is '$(cat a/.bin/commit)', expected $c1"
cmp -s a/.bin/tool from/.bin/tool || fail "a's binary is not from's"
[ -x a/.bin/tool ] || fail "a's binary is not executable"
# A second call changes nothing.
pin a tool "$c1" from > /dev/null || fail "the second call failed"
cmp -s a/.bin/tool from/.bin/tool || fail "the second call changed a's binary"

# A folder pinned to another commit is refused, its pin kept.
mkdir -p b/.bin; echo "$c2" > b/.bin/commit
rc=0; msg="$(pin b tool "$c1" from)" || rc=$?
[ "$rc" -eq 2 ] || fail "a mismatched pin exited $rc, expected 2"
[[ "$msg" == *"$c2"*"$c1"* ]] || fail "the refusal said '$msg'"
[ "$(cat b/.bin/commit)" = "$c2" ] && [ ! -e b/.bin/tool ] || fail "the refused call wrote to b"

# A COMMIT that is not a commit: refused before anything is written.
rc=0; msg="$(pin c tool nosuchcommit from)" || rc=$?
[ "$rc" -eq 2 ] || fail "a bad COMMIT exited $rc, expected 2"
[[ "$msg" == *"'nosuchcommit'"* ]] || fail "the refusal said '$msg'"
[ ! -e c ] || fail "the refused call created c"

# FROM pinned to another commit: not copied; the commit is built instead (which fails in this
# repository, which has no build scripts, and says so).
rc=0; msg="$(pin d tool "$c2" from)" || rc=$?
[ "$rc" -eq 2 ] || fail "the build of c2 exited $rc, expected 2"
[[ "$msg" == *"building tool at $c2 failed"* ]] || fail "the build failure said '$msg'"
[ ! -e d/.bin/tool ] || fail "d got from's binary of another commit"
[ "$(git worktree list | wc -l)" -eq 1 ] || fail "a worktree was left behind"

# need_runs, on seeds 3-5 of an arm: 3 and 4 complete, 5 diverged, 6 unfinished.
for k in 3 4; do mkdir -p arm/seed_$k; : > arm/seed_$k/episodes.csv; done
mkdir -p arm/seed_5 arm/seed_6; echo "diverged at episode 7" > arm/seed_5/FAILED; : > arm/seed_6/checkpoint
need() { ( source "$lib"; failed=""; need_runs "$@"; printf '%s' "$failed" ) 2>&1; }
msg="$(need who arm 3 2 hint)" || fail "complete seeds 3-4 were refused: $msg"
[ -z "$msg" ] || fail "complete seeds said '$msg'"
rc=0; msg="$(need who arm 3 3 'seeds 3-5')" || rc=$?
[ "$rc" -eq 2 ] && [ "$msg" = "who: arm/seed_5 is not complete (its FAILED file: diverged at episode 7); expected seeds 3-5" ] || fail "a diverged run without --diverged: exit $rc, '$msg'"
msg="$(need --diverged who arm 3 3 hint)" || fail "--diverged refused a FAILED run: $msg"
[ "$msg" = "arm/seed_5" ] || fail "--diverged listed '$msg', expected arm/seed_5"
# `failed` unset before the first call (set -u): the helper starts it.
msg="$( ( set -u; source "$lib"; unset failed; need_runs --diverged w arm 5 1 h; need_runs --diverged w arm 5 1 h; printf '%s' "$failed" ) 2>&1)"
[ "$msg" = "arm/seed_5" ] || fail "two calls listed '$msg', expected arm/seed_5 once"
rc=0; msg="$(need --diverged who arm 3 4 'seeds 3-6')" || rc=$?
[ "$rc" -eq 2 ] && [ "$msg" = "who: arm/seed_6 is neither complete nor diverged; expected seeds 3-6" ] || fail "an unfinished run: exit $rc, '$msg'"
rc=0; msg="$(need who nosuch 0 1 h)" || rc=$?
[ "$rc" -eq 2 ] && [ "$msg" = "who: nosuch/seed_0 is not complete (not finished); expected h" ] || fail "a missing folder: exit $rc, '$msg'"
for bad in "x 1" "0 0" "-1 2" "0 x"; do
  rc=0; msg="$(need who arm $bad h)" || rc=$?
  [ "$rc" -eq 2 ] && [[ "$msg" == "need_runs: FIRST '${bad% *}' and N '${bad#* }'"* ]] || fail "FIRST N '$bad': exit $rc, '$msg'"
done

# matched_value, with a stand-in tool that counts its calls and fails on the argument "bad".
mkdir -p experiments m
cat > experiments/matched_horizon.py <<'PY'
import sys
open("calls", "a").write("x")
if "bad" in sys.argv:
    sys.exit(print("no learning step", file=sys.stderr) or 2)
print("1.25"); print("from seeds " + " ".join(sys.argv[1:]), file=sys.stderr)
PY
value() { ( source "$lib"; matched_value "$@"; echo "$matched" ) 2>&1; }
[ "$(value m/h.txt arm 10 20)" = 1.25 ] || fail "matched_value did not give the tool's value"
[ "$(value m/h.txt other 99 1)" = 1.25 ] || fail "the kept value was not used"
[ "$(cat calls)" = x ] || fail "the tool ran $(wc -c < calls) times, expected once"
[ "$(cat m/h_source.txt)" = "from seeds arm 10 20" ] || fail "the source file holds '$(cat m/h_source.txt)'"
rc=0; msg="$(value m/bad.txt bad)" || rc=$?
[ "$rc" -eq 2 ] && [ "$msg" = "no learning step" ] || fail "a failing tool: exit $rc, '$msg'"
[ ! -e m/bad.txt ] && [ ! -e m/bad.txt.tmp ] && [ ! -e m/bad_source.txt ] || fail "a failing tool left files: $(ls m)"

# cv1_study_setup, with the pin set to c1 and a stand-in binary that records its arguments.
mkdir -p cv1/.bin
echo "$c1" > cv1/.bin/commit
printf '#!/bin/sh\necho "$*" >> "$(dirname "$0")/../calls.txt"\necho "$OPENBLAS_NUM_THREADS $OMP_NUM_THREADS" > "$(dirname "$0")/../threads.txt"\n' > cv1/.bin/paper_cartpole
chmod +x cv1/.bin/paper_cartpole
msg="$( ( source "$lib"; root=/R; cv1_pin="$c1"; cv1_study_setup f cv1 --preset defaults --sim-update weight
          study_run arm 10 adaptive,none --first-seed 10; echo "$episodes" ) 2>&1)" || fail "cv1_study_setup failed: $msg"
[ "$msg" = 100 ] || fail "episodes '$msg', expected 100"
cmp -s f/.bin/paper_cartpole cv1/.bin/paper_cartpole && [ "$(cat f/.bin/commit)" = "$c1" ] || fail "f's pin is not cv1's"
want="--env CartPole-v1 --episodes 100 --jobs 2 --checkpoint-every 10 --log-level warn --plot-script /R/experiments/plot_paper_cartpole.gp --preset defaults --sim-update weight --seeds 10 --strategies adaptive,none --out f/arm --first-seed 10"
[ "$(cat f/calls.txt)" = "$want" ] || fail "the run got '$(cat f/calls.txt)', expected '$want'"
[ "$(cat f/threads.txt)" = "1 1" ] || fail "the run's OPENBLAS_NUM_THREADS and OMP_NUM_THREADS are '$(cat f/threads.txt)', expected 1 1"
[[ "$(cat f/invocations.txt)" == "arm --seeds 10 --strategies adaptive,none --first-seed 10: "*", exit 0 (commit $c1, "* ]] ||
  fail "the log line is '$(cat f/invocations.txt)'"
[ "$( ( source "$lib"; root=/R; cv1_pin="$c1"; STUDY_EPISODES=2 cv1_study_setup g cv1; echo "${common[*]}" ) )" = \
  "--env CartPole-v1 --episodes 2 --jobs 2 --checkpoint-every 10 --log-level warn --plot-script /R/experiments/plot_paper_cartpole.gp" ] ||
  fail "STUDY_EPISODES did not shorten the runs"

# link_report, on `arm` of the need_runs case (seeds 3-4 complete, 5 diverged), with a stand-in
# report tool that records its arguments.
printf 'import sys\nopen("sd_args.txt", "w").write(" ".join(sys.argv[1:]))\n' > experiments/strategy_differences.py
msg="$( ( source "$lib"; failed=""; episodes=100; link_report who rep 3 3 "r=1:none" "r=1" arm none arm; printf '%s' "$failed" ) 2>&1)" ||
  fail "link_report failed: $msg"
[ "$msg" = "arm/seed_5" ] || fail "link_report listed '$msg', expected arm/seed_5"
[ "$(ls rep/r=1 | tr '\n' ' ')" = "seed_3 seed_4 " ] && [ -L rep/none/seed_3 ] && [ ! -e rep/none/seed_5 ] || fail "link_report linked $(ls -R rep)"
[ "$(cat sd_args.txt)" = "rep --report --threshold 475 --window 10 --detect 25 --write rep --pairs r=1:none" ] ||
  fail "the report got '$(cat sd_args.txt)'"

mkdir -p k/all/x
echo one > k/all/x/s.md; echo two > k/all/t.md
( source "$lib"; keep_copies k a.md=all/x/s.md b.md=all/t.md ) || fail "keep_copies failed"
[ "$(cat k/a.md)" = one ] && [ "$(cat k/b.md)" = two ] && [ -z "$(ls k | grep tmp || true)" ] || fail "keep_copies wrote $(ls k)"
rc=0; msg="$( ( source "$lib"; keep_copies k e.md=all/t.md c.md=all/missing.md d.md=all/t.md ) 2>&1)" || rc=$?
[ "$rc" -eq 2 ] && [ "$msg" = "keep_copies: k/all/missing.md does not exist; expected a report the study wrote" ] &&
  [ -e k/e.md ] && [ ! -e k/c.md ] && [ ! -e k/d.md ] || fail "a missing source: exit $rc, '$msg', files $(ls k)"
echo "study_lib_test: ok"
